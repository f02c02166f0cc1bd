// A job's life (lifecycle.h): admission, state changes, records and events, partial and
// final images.
#include "lifecycle.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "checkpoint.h"
#include "job_history.h"
#include "retention.h"
#include "scheduling.h"
#include "tessera/error.h"
#include "tessera/image.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;
using Lease = LeaseTable::Lease;

namespace {
const std::vector<v1::UnitAttempt> kNoAttempts;
constexpr const char* kFinalState = "final.bin";

void writeFile(const fs::path& p, const std::string& bytes, bool fsync) {
    const fs::path tmp = p.string() + ".tmp";
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throwError("cannot write {}: {}", tmp.string(), std::strerror(errno));
    for (size_t off = 0; off < bytes.size();) {
        const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0 || (fsync && off + size_t(n) == bytes.size() && ::fsync(fd) != 0)) {
            const std::string why = std::strerror(errno);
            ::close(fd);
            throwError("cannot write {}: {}", tmp.string(), why);
        }
        off += size_t(n);
    }
    ::close(fd);
    fs::rename(tmp, p);
}
}  // namespace

Status JobLifecycle::build(v1::JobSpec spec, const UnitSizing& sizing, std::unique_ptr<Job>* out,
                           bool* sized) const {
    // checkSpec puts in the default tile size, which sizing may then enlarge.
    const bool tileFree = spec.tile_size() == 0;
    if (Status st = checkSpec(
            spec, s_.opts.limits, [this](const Digest& d) { return s_.blobs.has(d); },
            [this](const Digest& d) { return s_.blobs.read(d); });
        !st.ok())
        return st;
    *sized = sizeToUnitTime(&spec, tileFree, sizing);
    auto job = std::make_unique<Job>();
    job->rec.spec = std::move(spec);
    job->memoryBytes = jobMemoryBytes(job->rec.spec);
    try {
        job->units = UnitBook(unitLayoutOf(job->rec.spec), s_.opts.maxUnitsPerJob);
        job->startTraining();
    } catch (const Error& e) {
        return Status(StatusCode::INVALID_ARGUMENT, e.what());
    }
    if (job->rec.spec.has_reference()) {
        // Kept (it is counted in jobMemoryBytes) for every log row.
        try {
            job->reference = logs_.loadReference(job->rec.spec);
        } catch (const std::exception& e) {
            return Status(StatusCode::INVALID_ARGUMENT, fmt::format("the reference: {}", e.what()));
        }
    }
    job->units.scheduleInitial();
    *out = std::move(job);
    return Status::OK;
}

Status JobLifecycle::admitMemory(uint64_t bytes) const {
    const uint64_t reserved = s_.jobs.memoryReserved(), limit = s_.opts.limits.maxMemory;
    if (reserved + bytes <= limit) return Status::OK;
    return Status(StatusCode::RESOURCE_EXHAUSTED,
                  fmt::format("the job needs {:.2f} GiB of merge buffers and the queued and "
                              "running jobs hold {:.2f} GiB of the {:.2f} GiB all jobs may use "
                              "(--max-memory): wait for a job to finish",
                              double(bytes) / double(1 << 30), double(reserved) / double(1 << 30),
                              double(limit) / double(1 << 30)));
}

bool JobLifecycle::openJournal(Job& j, Status* error) {
    try {
        j.journal = std::make_shared<Journal>(s_.jobDir(j.rec.id), s_.opts.fsync);
        if (s_.opts.syncFunction) j.journal->setSyncFunctionForTesting(s_.opts.syncFunction);
    } catch (const std::exception& e) {
        s_.storage.failed("creating a job's journal", e.what());
        *error = Status(StatusCode::UNAVAILABLE,
                        fmt::format("the coordinator cannot write its state folder: {}", e.what()));
        return false;
    }
    return true;
}

Status JobLifecycle::submit(std::unique_lock<std::mutex>& lk, v1::JobSpec spec, std::string* jobId,
                            const std::string& client) {
    const Limits& lim = s_.opts.limits;
    spec.clear_earlier_spp();  // the coordinator's, set by an extension
    // Before its blobs are looked at, until it is recorded: garbage collection spares them.
    const BlobPins pinned(s_.blobHolds, spec);
    const UnitSizing sizing{s_.unitRates.rate(unitRateKey(spec)), s_.opts.unitSeconds,
                            fleet_.onlineCount(), fleet_.onlineThreads()};
    // Checking every file and decoding the reference take a while: without the lock.
    std::unique_ptr<Job> job;
    bool sized = false;
    {
        lk.unlock();
        // Declared after the pins: the lock is back before they go, also if build throws.
        const Relock relock(lk);
        if (Status st = build(std::move(spec), sizing, &job, &sized); !st.ok()) return st;
    }

    if (const uint32_t active = s_.jobs.activeOf(client); active >= lim.maxActiveJobsPerClient)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("{} jobs of this client are queued or running; the limit is {} "
                                  "(--max-jobs-per-client): wait for one to finish",
                                  active, lim.maxActiveJobsPerClient));
    if (Status st = admitMemory(job->memoryBytes); !st.ok()) return st;
    if (s_.storage.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot write its state folder: {}", s_.storage.message()));
    job->rec.client = client;
    job->order = s_.jobs.nextOrder();
    job->rec.seq = job->order;
    job->rec.id = fmt::format("job-{}-{}", s_.instance, job->order);
    job->rec.submittedUnix = farm::nowUnix();
    // The first checkpoint comes a period after the first merges, not right at the first.
    job->lastCheckpoint = Clock::now();
    if (Status st; !openJournal(*job, &st)) return st;
    *jobId = job->rec.id;
    Job& j = *job;
    logs_.openLog(j);
    s_.jobs.add(std::move(job));
    spdlog::info(
        "job={} event=submitted name={} size={}x{} spp={} tiles={} passes={} "
        "pass_spp={}{} priority={} buffer_mib={:.1f}",
        j.rec.id, j.rec.spec.name(), j.rec.spec.width(), j.rec.spec.height(), j.rec.spec.spp(),
        j.units.tileCount(), j.units.passCount(),
        j.units.passCount() ? j.units.passes()[0].count() : 0,
        sized ? " (sized to --unit-seconds)" : "", j.rec.spec.priority(),
        double(j.memoryBytes) / double(1 << 20));
    setState(j, v1::JOB_STATE_QUEUED, "submitted");
    s_.workCv.notify_all();
    return Status::OK;
}

job::JobImage& JobLifecycle::buffer(Job& j) {
    if (!j.hasBuffer()) j.merged.reset(j.rec.spec.width(), j.rec.spec.height());
    return j.merged;
}

void JobLifecycle::setState(Job& j, v1::JobState s, const std::string& message) {
    if (s == v1::JOB_STATE_RUNNING) {
        // A retried job goes on from the render time it had, so that rates and ETAs count
        // the units it kept.
        j.rec.startedUnix = farm::nowUnix() - j.renderSeconds;
        j.startedSteady = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(j.renderSeconds));
    }
    if (farm::isTerminal(s)) {
        j.rec.finishedUnix = farm::nowUnix();
        if (j.rec.startedUnix > 0 && !j.renderEnded)
            j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
        j.renderEnded = true;
    }
    if (farm::isTerminal(s)) {
        // What its units showed is all that remains of them after a restart.
        j.historyUnsaved = true;
        // A done job is served from its result files, a failed or cancelled one from the
        // partial image written here: no ended job holds merge buffers.
        if (j.hasBuffer()) {
            j.rec.invalidSamples = j.acc().invalidSamples();
            j.rec.samplesTotal = j.acc().totalSamples();
        }
        if (s != v1::JOB_STATE_DONE) keepPartial(j);
        // A done job's state is kept (final.bin) for an extension, unless none is wanted.
        if (s == v1::JOB_STATE_DONE && s_.opts.retention.extendSeconds > 0)
            j.finalState = std::move(j.merged);
        j.merged = job::JobImage();  // moved to the partial writer, or freed
        if (j.training) j.training->release();
    }
    j.rec.state = s;
    j.holdUnits(s == v1::JOB_STATE_PAUSED);
    spdlog::info("job={} event=state state={} {}", j.rec.id, farm::stateName(s), message);
    pushEvent(j, v1::EVENT_KIND_STATE, message);
    persist(j);
    if (farm::isTerminal(s)) {
        j.log.close();  // its file stays beside the results
        j.reference = Image();
        // The record above is final: the journal and checkpoint have nothing left to protect.
        j.journal.reset();
        removeFilesOfEnded(j);
    }
}

void JobLifecycle::removeFilesOfEnded(Job& j) {
    // A checkpoint being written or a result being synced still use them: the checkpointer
    // removes them once neither does.
    j.filesLeft = j.checkpointing || *j.syncing > 0;
    if (!j.filesLeft) removeJobFiles(j);
}

void JobLifecycle::removeLeftFiles() {
    for (auto& [id, j] : s_.jobs.all())
        if (j->filesLeft && farm::isTerminal(j->rec.state)) removeFilesOfEnded(*j);
}

void JobLifecycle::removeJobFiles(const Job& j) {
    const fs::path dir = s_.jobDir(j.rec.id);
    std::error_code ec;
    if (j.rec.state != v1::JOB_STATE_DONE) {
        fs::remove_all(dir, ec);
        return;
    }
    for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator();
         it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.rfind(kFinalState, 0) == 0) continue;  // and its .tmp, being written
        std::error_code rec;
        fs::remove_all(it->path(), rec);
    }
}

void JobLifecycle::keepFinalState(std::unique_lock<std::mutex>* lk, Job& job) {
    if (job.finalState.width() == 0 || job.writingResult) return;
    job::JobImage state = std::move(job.finalState);
    job.finalState = job::JobImage();
    std::vector<bool> merged(job.units.size());
    for (uint32_t u = 0; u < merged.size(); ++u) merged[u] = job.units[u].state == UnitState::Done;
    const std::string id = job.rec.id;
    const fs::path dir = s_.jobDir(id);
    // Retention and delete wait while it is written, as for the result.
    job.writingResult = true;
    if (lk) lk->unlock();
    std::string error;
    try {
        std::string cp;
        {
            const std::string bytes = state.save();
            state = job::JobImage();
            cp = encodeCheckpoint(merged, bytes);
        }
        fs::create_directories(dir);
        writeFile(dir / kFinalState, cp, s_.opts.fsync);
    } catch (const std::exception& e) {
        error = e.what();
    }
    if (lk) lk->lock();
    Job* j = s_.jobs.find(id);
    if (j) j->writingResult = false;
    // An extension waits for it.
    s_.partialCv.notify_all();
    if (!error.empty())
        spdlog::warn("job={} event=final-state-not-kept error=\"{}\": it cannot be extended", id,
                     error);
}

Status JobLifecycle::reopen(std::unique_lock<std::mutex>& lk, const std::string& id,
                            job::JobImage* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    const fs::path dir = s_.jobDir(id);
    const uint32_t n = uint32_t(j->units.size());
    const int width = j->rec.spec.width(), height = j->rec.spec.height();
    j->writingResult = true;
    lk.unlock();
    std::string bad;
    job::JobImage e;
    std::vector<bool> merged;
    try {
        std::ifstream in(dir / kFinalState, std::ios::binary);
        if (!in)
            throwError(
                "it no longer keeps its merge state (a done job keeps it for "
                "--extend-seconds after it ended and while the ended jobs' bytes are within "
                "--max-ended-bytes; none is kept by a job that ended just before a restart "
                "or on an older version)");
        std::ostringstream ss;
        ss << in.rdbuf();
        const std::string bytes = std::move(ss).str();
        Checkpoint c;
        if (bad = decodeCheckpoint(bytes, n, &c); bad.empty()) {
            e.load(std::string(c.estimator));
            if (e.width() != width || e.height() != height) bad = "it is of another image size";
            merged = std::move(c.merged);
        } else {
            bad = "its merge state cannot be used: " + bad;
        }
    } catch (const std::exception& ex) {
        bad = ex.what();
    }
    lk.lock();
    j = s_.jobs.find(id);
    if (j) j->writingResult = false;
    if (!j) return unknownJob(id);
    if (bad.empty())
        for (uint32_t u = 0; u < n && bad.empty(); ++u)
            if (merged[u] != (j->units[u].state == UnitState::Done))
                bad = "its merge state does not match its units";
    if (!bad.empty())
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} cannot be extended: {}; submit it again with the spp "
                                  "you want",
                                  id, bad));
    *out = std::move(e);
    return Status::OK;
}

void JobLifecycle::keepPartial(Job& j) {
    if (!j.hasBuffer() || j.units.done() == 0) return;
    // Resolving and writing a large image takes seconds: the checkpointer thread does it
    // without the lock (writePartials); the buffers go with it.
    PartialImage p;
    p.jobId = j.rec.id;
    p.adaptive = j.units.adaptive();
    p.meta = j.metadata(/*partial=*/true);
    p.merged = std::move(j.merged);
    s_.partials.push_back(std::move(p));
    j.partialPending = true;
    s_.stopCv.notify_all();
}

void JobLifecycle::writePartials(std::unique_lock<std::mutex>& lk) {
    std::vector<PartialImage> todo;
    todo.swap(s_.partials);
    for (PartialImage& p : todo) {
        lk.unlock();
        const fs::path exr = s_.resultsDir / (p.jobId + ".partial.exr");
        std::string error;
        try {
            writeExr(exr.string(),
                     p.adaptive ? p.merged.resolve() : p.merged.accumulator().resolve(), p.meta);
        } catch (const std::exception& e) {
            error = e.what();
        }
        p.merged = job::JobImage();
        lk.lock();
        Job* j = s_.jobs.find(p.jobId);
        if (j) j->partialPending = false;
        s_.partialCv.notify_all();
        if (!error.empty()) {
            s_.storage.failed("writing the partial image of " + p.jobId, error);
        } else if (j) {
            j->rec.resultExr = exr.string();
            persist(*j);
        }
    }
}

void JobLifecycle::persist(Job& j) {
    if (j.hasBuffer()) {
        j.rec.invalidSamples = j.acc().invalidSamples();
        j.rec.samplesTotal = j.acc().totalSamples();
    }
    j.rec.errorEstimate = j.errorEstimate;
    j.rec.estimateReliability = j.estimateReliability;
    if (j.rec.state == v1::JOB_STATE_RUNNING || j.rec.state == v1::JOB_STATE_PAUSED ||
        farm::isTerminal(j.rec.state))
        j.rec.renderSeconds = j.seconds();
    try {
        // The record first: the history and failures are saved against it.
        s_.store->saveJob(j.rec);
        if (j.historyUnsaved) {
            s_.store->saveJobHistory(j.rec.id, encodeJobHistory(j));
            j.historyUnsaved = false;
        }
        while (!j.failuresUnsaved.empty()) {
            const uint32_t u = *j.failuresUnsaved.begin();
            const auto f = j.failures.find(u);
            s_.store->saveUnitFailures(
                j.rec.id, u, encodeUnitFailures(f == j.failures.end() ? kNoAttempts : f->second));
            j.failuresUnsaved.erase(j.failuresUnsaved.begin());
        }
    } catch (const std::exception& e) {
        // The job goes on in memory; what was not saved is retried at the next save.
        s_.storage.failed("saving job " + j.rec.id, e.what());
    }
}

void JobLifecycle::fail(Job& j, std::string error) {
    j.rec.error = std::move(error);
    revokeLeasesOf(j);
    setState(j, v1::JOB_STATE_FAILED, j.rec.error);
}

void JobLifecycle::revokeLeasesOf(Job& j) {
    for (const Lease& l : fleet_.endIf([&](const Lease& l) { return l.jobId == j.rec.id; }))
        spdlog::info("job={} unit={} worker={} lease={} event=revoked", j.rec.id, l.unit,
                     l.workerId, l.id);
    j.stopAllUnits();
}

Status JobLifecycle::cancel(const std::string& id, v1::JobState* state) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    if (!farm::isTerminal(j->rec.state)) {
        revokeLeasesOf(*j);
        setState(*j, v1::JOB_STATE_CANCELLED, "cancelled by the client");
    }
    *state = j->rec.state;
    return Status::OK;
}

void JobLifecycle::endRender(Job& j) {
    if (j.renderEnded) return;
    j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    j.renderEnded = true;
}

bool JobLifecycle::beginFinish(Job& j, FinalImage* f) {
    // An extension may have given it more units since its last merge.
    if (farm::isTerminal(j.rec.state) || j.writingResult || !j.units.drained()) return false;
    endRender(j);
    f->exr = s_.resultsDir / (j.rec.id + ".exr");
    f->png = s_.resultsDir / (j.rec.id + ".png");
    f->image = j.image();
    f->meta = j.metadata(/*partial=*/false);
    j.writingResult = true;
    return true;
}

std::string JobLifecycle::writeFinal(const FinalImage& f) {
    try {
        writeExr(f.exr.string(), f.image, f.meta);
        writePng(f.png.string(), f.image);
    } catch (const std::exception& e) {
        return e.what();
    }
    return {};
}

void JobLifecycle::endFinish(Job* j, const FinalImage& f, const std::string& error) {
    if (j) j->writingResult = false;
    if (!j || farm::isTerminal(j->rec.state)) {
        // Cancelled (or removed) while its result was being written: the result goes.
        std::error_code ec;
        fs::remove(f.exr, ec);
        fs::remove(f.png, ec);
        return;
    }
    if (!error.empty()) {
        // Every unit is merged and journaled: the job waits (running) until the result can
        // be written, instead of failing for a disk that comes back.
        s_.storage.failed("writing the result of " + j->rec.id, error);
        j->finishPending = true;
        return;
    }
    j->rec.resultExr = f.exr.string();
    j->rec.resultPng = f.png.string();
    setState(
        *j, v1::JOB_STATE_DONE,
        fmt::format("{} units merged, {} duplicates dropped", j->units.done(), j->rec.duplicates));
    j->finishPending = false;
}

void JobLifecycle::finish(Job& j) {
    FinalImage f;
    if (!beginFinish(j, &f)) return;
    endFinish(&j, f, writeFinal(f));
    keepFinalState(nullptr, j);
}

void JobLifecycle::finishUnlocked(const std::string& id) {
    // One final image at a time, as results and previews (its bytes are counted once in
    // the memory bound); resolveMu is taken before mu, as they take it.
    std::lock_guard<std::mutex> one(s_.resolveMu);
    std::unique_lock<std::mutex> lk(s_.mu);
    Job* j = s_.jobs.find(id);
    FinalImage f;
    if (!j || !beginFinish(*j, &f)) return;
    lk.unlock();
    const std::string error = writeFinal(f);
    f.image = Image();
    lk.lock();
    // Operations::remove and retention wait while the result is being written.
    endFinish(s_.jobs.find(id), f, error);
    if (Job* done = s_.jobs.find(id)) keepFinalState(&lk, *done);
}

void JobLifecycle::retryPendingFinishes(std::unique_lock<std::mutex>& lk) {
    std::vector<std::string> pending;
    for (auto& [id, j] : s_.jobs.all())
        if (j->finishPending && !farm::isTerminal(j->rec.state)) pending.push_back(id);
    lk.unlock();
    for (const std::string& id : pending) finishUnlocked(id);
    lk.lock();
}

void JobLifecycle::pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                             const std::string& worker, int unit) {
    events_.push(j.rec.id, j.event(kind, message, worker, unit));
}

}  // namespace tessera::coord
