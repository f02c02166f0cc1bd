#include "coordinator.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <fstream>
#include <random>
#include <sstream>

#include "random_id.h"
#include "tessera/error.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

namespace {

std::string readWhole(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    if (!in) throwError("cannot read {}", p.string());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
}

}  // namespace

Coordinator::Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store)
    : opts_(std::move(opts)), store_(std::move(store)), blobs_(opts_.stateDir / "blobs"),
      resultsDir_(opts_.stateDir / "results"), tmpDir_(opts_.stateDir / "tmp"),
      jobsDir_(opts_.stateDir / "jobs"),
      leases_(std::max(opts_.endedLeaseKeep, opts_.leaseTtl * 4), opts_.maxEndedLeases) {
    opts_.limits = resolveLimits(opts_.limits);
    fs::create_directories(resultsDir_);
    fs::create_directories(tmpDir_);
    fs::create_directories(jobsDir_);
    // What a killed coordinator left half-written: uploads, partial images being streamed.
    // No other process owns these (one coordinator per state folder).
    if (size_t n = blobs_.removeTemporaries(); n > 0)
        spdlog::warn("event=partial-uploads-removed count={} dir={}", n, blobs_.dir().string());
    std::error_code ec;
    for (auto& e : fs::directory_iterator(tmpDir_, ec)) fs::remove_all(e.path(), ec);
    instance_ = randomHex(2);
    recover();
    checkpointer_ = std::thread([this] {
        std::unique_lock<std::mutex> lk(mu_);
        while (!stopping_) {
            stopCv_.wait_for(lk, std::chrono::milliseconds(500));
            if (stopping_) break;
            lk.unlock();
            try {
                // While the state folder fails, a probe finds out when it works again: then
                // long polls hand out units and finished jobs write their results.
                if (storage_.failing() && storage_.probe(opts_.stateDir, opts_.syncFunction)) {
                    retryPendingFinishes();
                    std::lock_guard<std::mutex> g(mu_);
                    workCv_.notify_all();
                }
                writePartials();
                checkpointDue(false);
            } catch (const std::exception& e) {
                spdlog::error("event=checkpoint-failed error=\"{}\"", e.what());
            }
            lk.lock();
        }
    });
    reaper_ = std::thread([this] {
        auto period = std::max(std::chrono::milliseconds(20), opts_.leaseTtl / 10);
        std::unique_lock<std::mutex> lk(mu_);
        while (!stopping_) {
            workCv_.wait_for(lk, period);
            if (stopping_) break;
            lk.unlock();
            expireLeases();
            lk.lock();
        }
    });
}

Coordinator::~Coordinator() {
    shutdown();
    if (reaper_.joinable()) reaper_.join();
    if (checkpointer_.joinable()) checkpointer_.join();
}

void Coordinator::shutdown() {
    std::lock_guard<std::mutex> g(mu_);
    stopping_ = true;
    workCv_.notify_all();
    bufferCv_.notify_all();
    eventCv_.notify_all();
    stopCv_.notify_all();
}

Coordinator::Job* Coordinator::findJob(const std::string& id) {
    auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second.get();
}

Status Coordinator::submit(const v1::JobSpec& specIn, std::string* jobId,
                           const std::string& client) {
    v1::JobSpec spec = specIn;
    const Limits& lim = opts_.limits;
    if (Status st = checkSpec(spec, lim, [this](const Digest& d) { return blobs_.has(d); });
        !st.ok())
        return st;
    bool sized = false;
    if (spec.pass_spp() == 0 && spec.target_error() == 0 && opts_.unitSeconds > 0) {
        const uint64_t side = uint64_t(spec.tile_size());
        const uint64_t tiles = ((uint64_t(spec.width()) + side - 1) / side) *
                               ((uint64_t(spec.height()) + side - 1) / side);
        std::lock_guard<std::mutex> g(mu_);
        double rate = 0;
        for (const std::string& key : {rateKey(spec), std::string()})
            if (auto r = unitRates_.find(key); r != unitRates_.end() && r->second.seconds > 0) {
                rate = r->second.samples / r->second.seconds;
                break;
            }
        uint32_t online = 0;
        for (auto& [id, w] : workers_) online += isOnline(w) ? 1 : 0;
        if (rate > 0) {
            spec.set_pass_spp(passSppForUnitTime(spec.spp(), side * side, tiles, rate,
                                                 opts_.unitSeconds, online));
            sized = true;
        }
    }

    auto job = std::make_unique<Job>();
    job->rec.spec = std::move(spec);
    job->memoryBytes = jobMemoryBytes(job->rec.spec);
    try {
        setupUnits(*job, opts_.maxUnitsPerJob);
    } catch (const Error& e) {
        return Status(StatusCode::INVALID_ARGUMENT, e.what());
    }
    if (job->rec.spec.has_reference()) {
        // Decoded before the lock; kept (it is counted in jobMemoryBytes) for every log row.
        try {
            job->reference = loadReference(job->rec.spec);
        } catch (const std::exception& e) {
            return Status(StatusCode::INVALID_ARGUMENT, fmt::format("the reference: {}", e.what()));
        }
    }
    const uint32_t nTiles = uint32_t(job->tiles.size());
    uint32_t initialPasses = job->adaptive ? job->minPasses : uint32_t(job->passes.size());
    for (uint32_t u = 0; u < initialPasses * nTiles; ++u) job->pending.insert({0.0, u});
    if (job->adaptive) job->tileScheduled.assign(nTiles, initialPasses);

    std::lock_guard<std::mutex> g(mu_);
    uint32_t active = 0;
    for (auto& [id, other] : jobs_)
        active += other->rec.client == client && !farm::isTerminal(other->rec.state);
    if (active >= lim.maxActiveJobsPerClient)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("{} jobs of this client are queued or running; the limit is {} "
                                  "(--max-jobs-per-client): wait for one to finish",
                                  active, lim.maxActiveJobsPerClient));
    if (const uint64_t reserved = memoryReserved(); reserved + job->memoryBytes > lim.maxMemory)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("the job needs {:.2f} GiB of merge buffers and the queued and "
                                  "running jobs hold {:.2f} GiB of the {:.2f} GiB all jobs may use "
                                  "(--max-memory): wait for a job to finish",
                                  double(job->memoryBytes) / double(1 << 30),
                                  double(reserved) / double(1 << 30),
                                  double(lim.maxMemory) / double(1 << 30)));
    if (storage_.failing())
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot write its state folder: {}",
                                  storage_.message()));
    job->rec.client = client;
    job->order = nextJob_++;
    job->rec.seq = job->order;
    job->rec.id = fmt::format("job-{}-{}", instance_, job->order);
    job->rec.submittedUnix = farm::nowUnix();
    // The first checkpoint comes a period after the first merges, not right at the first.
    job->lastCheckpoint = Clock::now();
    try {
        job->journal = std::make_shared<Journal>(jobDir(job->rec.id), opts_.fsync);
        if (opts_.syncFunction) job->journal->setSyncFunctionForTesting(opts_.syncFunction);
    } catch (const std::exception& e) {
        storage_.failed("creating a job's journal", e.what());
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot write its state folder: {}", e.what()));
    }
    *jobId = job->rec.id;
    Job& j = *job;
    openLog(j);
    jobs_[j.rec.id] = std::move(job);
    spdlog::info("job={} event=submitted name={} size={}x{} spp={} tiles={} passes={} "
                 "pass_spp={}{} priority={} buffer_mib={:.1f}",
                 j.rec.id, j.rec.spec.name(), j.rec.spec.width(), j.rec.spec.height(),
                 j.rec.spec.spp(), j.tiles.size(), j.passes.size(),
                 j.passes.empty() ? 0 : j.passes[0].count(), sized ? " (sized to --unit-seconds)" : "",
                 j.rec.spec.priority(), double(j.memoryBytes) / double(1 << 20));
    setState(j, v1::JOB_STATE_QUEUED, "submitted");
    workCv_.notify_all();
    return Status::OK;
}

uint64_t Coordinator::memoryReserved() const {
    uint64_t n = 0;
    for (auto& [id, j] : jobs_)
        if (!farm::isTerminal(j->rec.state)) n += j->memoryBytes;
    return n;
}

ErrorEstimator& Coordinator::buffer(Job& j) {
    if (!hasBuffer(j)) j.estimator.reset(j.rec.spec.width(), j.rec.spec.height());
    return j.estimator;
}

void Coordinator::setupUnits(Job& j, uint64_t maxUnits) {
    const v1::JobSpec& spec = j.rec.spec;
    // Counted before anything is allocated: a huge image in 1-pixel tiles is refused here.
    if (spec.tile_size() <= 0) throwError("bad tile size {}", spec.tile_size());
    auto per = [&](int64_t n) { return uint64_t((n + spec.tile_size() - 1) / spec.tile_size()); };
    uint64_t tileCount = per(spec.width()) * per(spec.height());
    if (tileCount > maxUnits)
        throwError("the job would have {} tiles (limit {} units): use larger tiles", tileCount,
                   maxUnits);
    j.passes = makePasses(spec.spp(), spec.pass_spp());
    uint64_t nUnits = tileCount * j.passes.size();
    if (nUnits > maxUnits)
        throwError("the job would have {} units (limit {}): use larger tiles or passes", nUnits,
                   maxUnits);
    j.tiles = makeTiles(spec.width(), spec.height(), spec.tile_size());
    j.units.assign(nUnits, Unit{});
    j.passDone.assign(j.passes.size(), 0);
    const auto nTiles = uint32_t(j.tiles.size()), nPasses = uint32_t(j.passes.size());
    j.adaptive = spec.target_error() > 0;
    // Below two passes a tile has no error estimate; four make it trustworthy (the estimate
    // is validated from four passes on, see tests/convergence).
    j.minPasses = std::min(nPasses, spec.min_passes() ? std::max(2u, spec.min_passes()) : 4u);
    if (j.adaptive) {
        j.tileScheduled.assign(nTiles, 0);
        j.tileMerged.assign(nTiles, 0);
        j.tileError.assign(nTiles, INFINITY);
        j.tileReliable.assign(nTiles, 0);
    }
}

void Coordinator::fillInfo(const Job& j, v1::JobInfo* o) const {
    const auto& s = j.rec.spec;
    o->set_job_id(j.rec.id);
    o->set_name(s.name());
    o->set_state(j.rec.state);
    o->set_priority(s.priority());
    o->set_width(s.width());
    o->set_height(s.height());
    o->set_spp(s.spp());
    o->set_seed(s.seed());
    o->set_tile_size(s.tile_size());
    o->set_tiles(uint32_t(j.tiles.size()));
    o->set_passes(uint32_t(j.passes.size()));
    o->set_units_total(uint32_t(j.units.size()));
    o->set_units_done(j.done);
    o->set_units_leased(j.leased);
    o->set_passes_done(j.passesDone);
    o->set_spp_reached(j.passesDone ? j.passes[j.passesDone - 1].end : 0);
    o->set_error(j.rec.error);
    o->set_duplicates_dropped(j.rec.duplicates);
    o->set_failed_attempts(j.rec.failedAttempts);
    // A finished job's buffer is gone (and a queued one has none yet): the record keeps the
    // totals.
    const bool buffer = hasBuffer(j);
    o->set_invalid_samples(buffer ? acc(j).invalidSamples() : j.rec.invalidSamples);
    o->set_error_estimate(j.errorEstimate);
    o->set_target_error(s.target_error());
    o->set_samples_total(buffer ? acc(j).totalSamples() : j.rec.samplesTotal);
    uint64_t sppMax = j.passesDone ? j.passes[j.passesDone - 1].end : 0;
    for (uint32_t m : j.tileMerged) sppMax = std::max(sppMax, m ? j.passes[m - 1].end : 0);
    o->set_spp_max_reached(sppMax);
    o->set_submitted_unix(j.rec.submittedUnix);
    o->set_started_unix(j.rec.startedUnix);
    o->set_finished_unix(j.rec.finishedUnix);
    double secs = j.renderSeconds;
    if (j.rec.state == v1::JOB_STATE_RUNNING)
        secs = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    o->set_render_seconds(secs);
    o->set_integrator_name(s.integrator_name());
    if (!farm::isTerminal(j.rec.state)) o->set_storage_error(storage_.message());
}

void Coordinator::pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                            const std::string& worker, int unit) {
    v1::WatchJobReply e;
    e.set_sequence(j.events.size() + 1);
    e.set_kind(kind);
    e.set_state(j.rec.state);
    if (unit >= 0) {
        const UnitId id = unitId(j, uint32_t(unit));
        e.set_pass(id.pass);
        e.set_tile(id.tile);
    }
    e.set_units_done(j.done);
    e.set_units_total(uint32_t(j.units.size()));
    e.set_spp_reached(j.passesDone ? j.passes[j.passesDone - 1].end : 0);
    e.set_error_estimate(j.errorEstimate);
    e.set_message(message);
    e.set_time_unix(farm::nowUnix());
    e.set_worker(worker);
    j.events.push_back(std::move(e));
    eventCv_.notify_all();
}

void Coordinator::setState(Job& j, v1::JobState s, const std::string& message) {
    if (s == v1::JOB_STATE_RUNNING) {
        // A retried job goes on from the render time it had, so that rates and ETAs count
        // the units it kept.
        j.rec.startedUnix = farm::nowUnix() - j.renderSeconds;
        j.startedSteady = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(j.renderSeconds));
    }
    if (farm::isTerminal(s)) {
        j.rec.finishedUnix = farm::nowUnix();
        if (j.rec.startedUnix > 0)
            j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    }
    if (farm::isTerminal(s)) {
        // A done job is served from its result files, a failed or cancelled one from the
        // partial image written here: no ended job holds merge buffers.
        if (hasBuffer(j)) {
            j.rec.invalidSamples = acc(j).invalidSamples();
            j.rec.samplesTotal = acc(j).totalSamples();
        }
        if (s != v1::JOB_STATE_DONE) keepPartial(j);
        j.estimator = ErrorEstimator();  // moved to the partial writer, or freed
    }
    j.rec.state = s;
    spdlog::info("job={} event=state state={} {}", j.rec.id, farm::stateName(s), message);
    pushEvent(j, v1::EVENT_KIND_STATE, message);
    persist(j);
    if (farm::isTerminal(s)) {
        j.log.close();  // its file stays beside the results
        j.reference = Image();
        // The record above is final: the journal and checkpoint have nothing left to protect.
        j.journal.reset();
        if (!j.checkpointing) {
            std::error_code ec;
            fs::remove_all(jobDir(j.rec.id), ec);
        }
    }
}

void Coordinator::keepPartial(Job& j) {
    if (!hasBuffer(j) || j.done == 0) return;
    // Resolving and writing a large image takes seconds: the checkpointer thread does it
    // without the lock (writePartials); the buffers go with it.
    Partial p;
    p.jobId = j.rec.id;
    p.adaptive = j.adaptive;
    p.meta = metadata(j, /*partial=*/true);
    p.estimator = std::move(j.estimator);
    partials_.push_back(std::move(p));
    j.partialPending = true;
    stopCv_.notify_all();
}

void Coordinator::writePartials() {
    std::vector<Partial> todo;
    {
        std::lock_guard<std::mutex> g(mu_);
        todo.swap(partials_);
    }
    for (Partial& p : todo) {
        const fs::path exr = resultsDir_ / (p.jobId + ".partial.exr");
        std::string error;
        try {
            writeExr(exr.string(), p.adaptive ? p.estimator.resolve() : p.estimator.accumulator().resolve(),
                     p.meta);
        } catch (const std::exception& e) {
            error = e.what();
        }
        p.estimator = ErrorEstimator();
        std::lock_guard<std::mutex> g(mu_);
        Job* j = findJob(p.jobId);
        if (j) j->partialPending = false;
        partialCv_.notify_all();
        if (!error.empty()) {
            storage_.failed("writing the partial image of " + p.jobId, error);
        } else if (j) {
            j->rec.resultExr = exr.string();
            persist(*j);
        }
    }
}

void Coordinator::awaitPartial(std::unique_lock<std::mutex>& lk, const std::string& id) {
    for (Job* j = findJob(id); j && j->partialPending; j = findJob(id)) {
        if (partialCv_.wait_for(lk, std::chrono::seconds(60)) == std::cv_status::timeout) break;
    }
}

void Coordinator::persist(Job& j) {
    if (hasBuffer(j)) {
        j.rec.invalidSamples = acc(j).invalidSamples();
        j.rec.samplesTotal = acc(j).totalSamples();
    }
    j.rec.errorEstimate = j.errorEstimate;
    if (j.rec.state == v1::JOB_STATE_RUNNING)
        j.rec.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    else if (farm::isTerminal(j.rec.state))
        j.rec.renderSeconds = j.renderSeconds;
    try {
        store_->saveJob(j.rec);
    } catch (const std::exception& e) {
        // The job goes on in memory; its record is retried at the next save.
        storage_.failed("saving job " + j.rec.id, e.what());
    }
}

Status Coordinator::getJob(const std::string& id, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    fillInfo(*j, out);
    return Status::OK;
}

std::vector<v1::JobInfo> Coordinator::listJobs(uint32_t pageSize, const std::string& pageToken,
                                              std::string* next) {
    if (pageSize == 0 || pageSize > kMaxPageSize) pageSize = kMaxPageSize;
    // The token is the submission order of the last job of the previous page: stable while
    // jobs come and go.
    uint64_t after = 0;
    if (!pageToken.empty()) {
        char* end = nullptr;
        after = std::strtoull(pageToken.c_str(), &end, 10);
        if (*end) after = std::numeric_limits<uint64_t>::max();  // no job follows a bad token
    }
    std::lock_guard<std::mutex> g(mu_);
    std::vector<const Job*> v;
    for (auto& [id, j] : jobs_)
        if (j->order > after) v.push_back(j.get());
    std::sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->order < b->order; });
    std::vector<v1::JobInfo> out;
    for (size_t i = 0; i < v.size() && i < pageSize; ++i) fillInfo(*v[i], &out.emplace_back());
    if (next) *next = v.size() > pageSize ? std::to_string(v[pageSize - 1]->order) : "";
    return out;
}

void Coordinator::revokeLeasesOf(Job& j) {
    leases_.endIf([&](const Lease& l) { return l.jobId == j.rec.id; },
                  [&](const Lease& l) {
                      j.units[l.unit].state = UnitState::Pending;
                      spdlog::info("job={} unit={} worker={} lease={} event=revoked", j.rec.id,
                                   l.unit, l.workerId, l.id);
                  });
    j.leased = 0;
    j.pending.clear();
}

Status Coordinator::cancel(const std::string& id, v1::JobState* state) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    if (!farm::isTerminal(j->rec.state)) {
        revokeLeasesOf(*j);
        setState(*j, v1::JOB_STATE_CANCELLED, "cancelled by the client");
    }
    *state = j->rec.state;
    return Status::OK;
}

Status Coordinator::waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                               std::vector<v1::WatchJobReply>* out, bool* ended) {
    std::unique_lock<std::mutex> lk(mu_);
    *ended = false;
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    for (;;) {
        if (after < j->events.size()) {
            for (size_t i = after; i < j->events.size(); ++i) out->push_back(j->events[i]);
            *ended = farm::isTerminal(j->rec.state);
            return Status::OK;
        }
        if (farm::isTerminal(j->rec.state)) {
            *ended = true;
            return Status::OK;
        }
        if (stopping_) return Status(StatusCode::UNAVAILABLE, "the coordinator is stopping");
        if (eventCv_.wait_until(lk, until) == std::cv_status::timeout) return Status::OK;
        j = findJob(id);  // it may have been deleted meanwhile
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("job '{}' was deleted", id));
    }
}

Status Coordinator::result(const std::string& id, bool partial, v1::ResultFormat format,
                           std::string* bytes, uint64_t* sppReached, bool* final) {
    // One image resolved at a time (its bytes are counted once in the memory bound).
    std::lock_guard<std::mutex> one(resolveMu_);
    Image img;
    ExrAttributes meta;
    std::string file;
    {
        std::unique_lock<std::mutex> g(mu_);
        awaitPartial(g, id);
        Job* j = findJob(id);
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
        *sppReached = j->passesDone ? j->passes[j->passesDone - 1].end : 0;
        *final = j->rec.state == v1::JOB_STATE_DONE;
        if (!*final && !partial)
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("job {} is {}; ask for the partial image instead", id,
                                      farm::stateName(j->rec.state)));
        if (farm::isTerminal(j->rec.state)) {
            if (j->rec.resultExr.empty())
                return Status(StatusCode::FAILED_PRECONDITION,
                              fmt::format("job {} is {} and nothing of it was merged", id,
                                          farm::stateName(j->rec.state)));
            file = *final && format == v1::RESULT_FORMAT_PNG ? j->rec.resultPng : j->rec.resultExr;
        } else {
            img = hasBuffer(*j) ? image(*j) : Image(j->rec.spec.width(), j->rec.spec.height());
            meta = metadata(*j, /*partial=*/true);
        }
    }
    try {
        if (!file.empty()) {
            // A done job's files as written; a partial one's PNG is made from its EXR.
            const bool convert = format == v1::RESULT_FORMAT_PNG && !*final;
            *bytes = convert ? encodePng(readExr(file)) : readWhole(file);
        } else if (format == v1::RESULT_FORMAT_PNG) {
            *bytes = encodePng(img);
        } else {
            static std::atomic<uint64_t> n{0};
            fs::path tmp = tmpDir_ / fmt::format("partial-{}-{}.exr", id, ++n);
            writeExr(tmp.string(), img, meta);
            *bytes = readWhole(tmp);
            fs::remove(tmp);
        }
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

std::vector<v1::WorkerInfo> Coordinator::listWorkers() {
    std::lock_guard<std::mutex> g(mu_);
    std::vector<v1::WorkerInfo> out;
    for (auto& [id, w] : workers_) fillWorker(id, w, &out.emplace_back());
    return out;
}

Status Coordinator::registerWorker(const v1::RegisterWorkerRequest& req,
                                   v1::RegisterWorkerReply* r) {
    for (auto [text, what] : {std::pair{&req.name(), "worker name"},
                              std::pair{&req.version(), "worker version"}})
        if (std::string bad = checkText(*text, kMaxIdentifierBytes, what); !bad.empty())
            return Status(StatusCode::INVALID_ARGUMENT, bad);
    std::lock_guard<std::mutex> g(mu_);
    Worker w;
    // The id names the worker in every later call: a random part keeps other workers from
    // acting in its name.
    w.rec.id = fmt::format("w-{}-{}-{}", instance_, nextWorker_++, randomHex(8));
    w.rec.name = req.name().empty() ? w.rec.id : req.name();
    w.rec.threads = req.threads();
    w.rec.memoryBytes = req.memory_bytes();
    w.rec.version = req.version();
    w.lastSeen = Clock::now();
    w.lastSeenUnix = farm::nowUnix();
    try {
        store_->saveWorker(w.rec);
    } catch (const std::exception& e) {
        storage_.failed("saving a worker", e.what());
    }
    spdlog::info("worker={} event=registered name={} threads={} version={}", w.rec.id,
                 w.rec.name, w.rec.threads, w.rec.version);
    r->set_worker_id(w.rec.id);
    r->set_lease_ttl_ms(uint32_t(opts_.leaseTtl.count()));
    r->set_heartbeat_interval_ms(uint32_t(std::max<int64_t>(10, opts_.leaseTtl.count() / 3)));
    workers_[w.rec.id] = std::move(w);
    return Status::OK;
}

bool Coordinator::assign(const std::string& workerId, v1::LeaseWorkReply* out) {
    if (!takesWork(workerId)) return false;
    Job* best = nullptr;
    for (auto& [id, jp] : jobs_) {
        Job& j = *jp;
        if (farm::isTerminal(j.rec.state) || j.pending.empty()) continue;
        auto f = j.rec.workerFailures.find(workerId);
        if (f != j.rec.workerFailures.end() && f->second >= opts_.blocklistAfter) continue;
        if (!best) {
            best = &j;
            continue;
        }
        int pj = j.rec.spec.priority(), pb = best->rec.spec.priority();
        if (pj != pb) {
            if (pj > pb) best = &j;
        } else if (j.served != best->served ? j.served < best->served : j.order < best->order) {
            best = &j;
        }
    }
    if (!best) return false;
    Job& j = *best;
    uint32_t u = j.pending.begin()->second;
    j.pending.erase(j.pending.begin());
    j.units[u].state = UnitState::Leased;
    ++j.leased;
    ++j.served;
    if (j.rec.state == v1::JOB_STATE_QUEUED) setState(j, v1::JOB_STATE_RUNNING, "first unit leased");

    Lease l;
    // Unguessable: whoever names a lease can complete or fail it.
    l.id = "l-" + randomHex(16);
    l.jobId = j.rec.id;
    l.workerId = workerId;
    l.unit = u;
    l.deadline = Clock::now() + opts_.leaseTtl;

    const auto [tileIdx, pass] = unitId(j, u);
    const Rect& t = j.tiles[tileIdx];
    out->set_has_work(true);
    out->set_lease_id(l.id);
    out->set_deadline_unix(farm::nowUnix() + double(opts_.leaseTtl.count()) / 1000.0);
    v1::WorkUnit* wu = out->mutable_unit();
    wu->set_job_id(j.rec.id);
    wu->set_unit(u);
    wu->set_tile_index(tileIdx);
    wu->set_pass(pass);
    wu->mutable_tile()->set_x0(t.x0);
    wu->mutable_tile()->set_y0(t.y0);
    wu->mutable_tile()->set_x1(t.x1);
    wu->mutable_tile()->set_y1(t.y1);
    wu->set_sample_begin(j.passes[pass].begin);
    wu->set_sample_end(j.passes[pass].end);
    wu->set_seed(j.rec.spec.seed());
    *wu->mutable_manifest() = j.rec.spec.manifest();
    wu->set_integrator(j.rec.spec.integrator());
    wu->set_sampler(j.rec.spec.sampler());
    wu->set_camera_convention(j.rec.spec.camera_convention());
    wu->set_width(j.rec.spec.width());
    wu->set_height(j.rec.spec.height());
    spdlog::debug("job={} unit={} worker={} lease={} event=leased tile={} pass={}", j.rec.id, u,
                  workerId, l.id, tileIdx, pass);
    leases_.add(std::move(l));
    return true;
}

Status Coordinator::lease(const std::string& workerId, std::chrono::milliseconds wait,
                          v1::LeaseWorkReply* out) {
    std::unique_lock<std::mutex> lk(mu_);
    auto until = Clock::now() + std::min(wait, std::chrono::milliseconds(30000));
    for (;;) {
        auto w = workers_.find(workerId);
        if (w == workers_.end())
            return Status(StatusCode::NOT_FOUND,
                          fmt::format("unknown worker '{}': register again", workerId));
        w->second.lastSeen = Clock::now();
        w->second.lastSeenUnix = farm::nowUnix();
        // While results cannot be recorded, rendering more would only waste the workers:
        // they wait here until the state folder takes writes again.
        if (!storage_.failing() && assign(workerId, out)) return Status::OK;
        if (stopping_ || workCv_.wait_until(lk, until) == std::cv_status::timeout) {
            out->set_has_work(false);
            return Status::OK;
        }
    }
}

Status Coordinator::heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatReply* out) {
    constexpr int kMaxLeasesPerHeartbeat = 1024;
    if (req.lease_ids_size() > kMaxLeasesPerHeartbeat)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a heartbeat names at most {} leases, not {}",
                                  kMaxLeasesPerHeartbeat, req.lease_ids_size()));
    std::lock_guard<std::mutex> g(mu_);
    auto w = workers_.find(req.worker_id());
    if (w == workers_.end())
        return Status(StatusCode::NOT_FOUND,
                      fmt::format("unknown worker '{}': register again", req.worker_id()));
    w->second.lastSeen = Clock::now();
    w->second.lastSeenUnix = farm::nowUnix();
    for (const std::string& id : req.lease_ids()) {
        Lease* l = leases_.find(id);
        if (!l || l->workerId != req.worker_id())
            out->add_revoked_lease_ids(id);
        else
            l->deadline = Clock::now() + opts_.leaseTtl;
    }
    return Status::OK;
}

void Coordinator::expireLeases() {
    std::lock_guard<std::mutex> g(mu_);
    auto now = Clock::now();
    bool any = false;
    leases_.endIf([&](const Lease& l) { return l.deadline <= now; },
                  [&](const Lease& l) {
                      Job* j = findJob(l.jobId);
                      if (j && j->units[l.unit].state == UnitState::Leased) {
                          j->units[l.unit].state = UnitState::Pending;
                          j->pending.insert({j->units[l.unit].key, l.unit});
                          --j->leased;
                      }
                      spdlog::warn("job={} unit={} worker={} lease={} event=lease-expired "
                                   "requeued",
                                   l.jobId, l.unit, l.workerId, l.id);
                      any = true;
                      ++leaseExpiries_;
                  },
                  now);
    if (any) workCv_.notify_all();
}

void Coordinator::failUnit(Job& j, uint32_t u, const std::string& workerId,
                           const std::string& msg) {
    Unit& unit = j.units[u];
    ++unit.attempts;
    ++j.rec.failedAttempts;
    int wf = ++j.rec.workerFailures[workerId];
    noteFailure(j, u, workerId, msg);
    try {
        store_->saveUnitAttempts(j.rec.id, u, unit.attempts);
    } catch (const std::exception& e) {
        storage_.failed("saving unit attempts of " + j.rec.id, e.what());
    }
    if (auto w = workers_.find(workerId); w != workers_.end()) ++w->second.failed;
    const auto [tileIdx, pass] = unitId(j, u);
    spdlog::warn("job={} unit={} worker={} event=unit-failed attempt={} error={}", j.rec.id, u,
                 workerId, unit.attempts, msg);
    if (wf == opts_.blocklistAfter)
        spdlog::warn("job={} worker={} event=blocklisted failures={}", j.rec.id, workerId, wf);
    if (unit.attempts >= opts_.maxAttempts) {
        unit.state = UnitState::Pending;
        j.rec.error = fmt::format("unit {} (tile {}, pass {}) failed {} times; last error from "
                                  "worker {}: {}",
                                  u, tileIdx, pass, unit.attempts, workerId, msg);
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
    } else {
        unit.state = UnitState::Pending;
        j.pending.insert({unit.key, u});
        persist(j);
        workCv_.notify_all();
    }
}

TileContract Coordinator::contract(const Job& j, uint32_t unit) const {
    const auto& spec = j.rec.spec;
    const UnitId id = unitId(j, unit);
    TileContract c;
    c.tile = j.tiles[id.tile];
    c.imageWidth = spec.width();
    c.imageHeight = spec.height();
    c.sampleBegin = j.passes[id.pass].begin;
    c.sampleEnd = j.passes[id.pass].end;
    if (spec.has_filter()) {
        c.region = regionOf(c.tile, spec.filter().border(), c.imageWidth, c.imageHeight);
        c.weightsKnown = true;
        c.weightMin = spec.filter().weight_min();
        c.weightMax = spec.filter().weight_max();
    } else if (hasBuffer(j)) {
        // Without the filter's facts, a tile's results must at least agree with each other.
        c.region = j.estimator.regionOf(c.tile);
    }
    return c;
}

Status Coordinator::complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    const std::string& lid = req.lease_id();
    std::string jobId;
    uint32_t unit = 0;
    TileContract want;
    bool needBuffer = false;
    {
        std::lock_guard<std::mutex> g(mu_);
        if (auto w = workers_.find(req.worker_id()); w != workers_.end()) {
            w->second.lastSeen = Clock::now();
            w->second.lastSeenUnix = farm::nowUnix();
        }
        const Lease* active = leases_.find(lid);
        const LeaseTable::Ended* ended = active ? nullptr : leases_.ended(lid);
        if (!active && !ended)
            return Status(StatusCode::NOT_FOUND, fmt::format("unknown lease '{}'", lid.substr(0, 64)));
        // Only the worker the lease was handed to may complete or fail it: anything else would
        // let one worker void another's work.
        if ((active ? active->workerId : ended->workerId) != req.worker_id())
            return Status(StatusCode::PERMISSION_DENIED,
                          fmt::format("lease {} was not handed to worker '{}'", lid,
                                      req.worker_id().substr(0, 64)));
        if (ended && ended->completed) {
            out->set_merged(false);
            out->set_note("lease already completed");
            return Status::OK;
        }
        if (ended) {
            Job* j = findJob(ended->jobId);
            if (j && req.has_tile_exr()) ++j->rec.duplicates;
            spdlog::info("job={} worker={} lease={} event=late-result dropped", ended->jobId,
                         req.worker_id(), lid);
            leases_.markCompleted(lid);
            out->set_merged(false);
            out->set_note("lease expired or revoked: result dropped");
            return Status::OK;
        }
        jobId = active->jobId;
        unit = active->unit;
        Job& j = *findJob(jobId);
        if (req.result_case() != v1::CompleteWorkRequest::kTileExr) {
            leases_.end(lid, /*completed=*/true);
            --j.leased;
            std::string msg = req.has_error() ? req.error() : "the worker sent no result";
            if (msg.size() > kMaxMessageTextBytes) msg = msg.substr(0, kMaxMessageTextBytes) + "…";
            failUnit(j, unit, req.worker_id(), msg);
            out->set_merged(false);
            out->set_note("failure recorded");
            return Status::OK;
        }
        // Nothing can be made durable now: the lease stays, the worker retries later.
        if (storage_.failing())
            return Status(StatusCode::UNAVAILABLE,
                          fmt::format("the coordinator cannot record results now: {}",
                                      storage_.message()));
        want = contract(j, unit);
        // One call allocates; the results that arrive meanwhile wait for its buffer instead of
        // each allocating one (a fleet's first wave would otherwise hold one per worker).
        needBuffer = !hasBuffer(j) && !j.allocatingBuffer;
        if (needBuffer) j.allocatingBuffer = true;
    }

    // Decoding and checking every value is the expensive part: without the lock.
    const auto mergeStart = Clock::now();
    WeightedTile tile;
    std::string bad;
    try {
        // The header first: a window the unit cannot have is refused before OpenEXR
        // allocates for it.
        bad = checkDataWindow(want, peekTileExrDataWindow(req.tile_exr()));
        if (bad.empty()) {
            tile = decodeTileExr(req.tile_exr());
            bad = checkTileResult(want, tile);
        }
    } catch (const std::exception& e) {
        bad = e.what();
    }
    const uint32_t crc = bad.empty() ? Journal::checksum(req.tile_exr()) : 0;
    // A job's first merge allocates its buffers (136 bytes a pixel: seconds for a large
    // image), here rather than under the lock that every call needs.
    ErrorEstimator fresh;
    if (bad.empty() && needBuffer) fresh.reset(want.imageWidth, want.imageHeight);

    std::unique_lock<std::mutex> lk(mu_);
    if (needBuffer) {
        if (Job* jp = findJob(jobId)) {
            if (!hasBuffer(*jp) && fresh.width() > 0 && !farm::isTerminal(jp->rec.state))
                jp->estimator = std::move(fresh);
            jp->allocatingBuffer = false;
        }
        bufferCv_.notify_all();
    } else {
        bufferCv_.wait(lk, [&] {
            Job* jp = findJob(jobId);
            return !jp || !jp->allocatingBuffer || stopping_;
        });
    }
    tileBytes_ += req.tile_exr().size();
    const bool stillActive = leases_.find(lid) != nullptr;
    Job* jp = findJob(jobId);
    if (!stillActive || !jp) {
        if (jp) ++jp->rec.duplicates;
        leases_.end(lid, /*completed=*/true);
        leases_.markCompleted(lid);
        out->set_merged(false);
        out->set_note("lease expired or revoked while decoding: result dropped");
        return Status::OK;
    }
    Job& j = *jp;
    if (!hasBuffer(j) && fresh.width() > 0 && !farm::isTerminal(j.rec.state))
        j.estimator = std::move(fresh);
    // The region of a job without filter facts may have been fixed by a result merged
    // meanwhile.
    if (bad.empty() && !want.region) {
        if (auto r = hasBuffer(j) ? j.estimator.regionOf(want.tile) : std::nullopt;
            r && !(*r == tile.region))
            bad = checkDataWindow(contract(j, unit), tile.region);
    }
    if (!bad.empty()) {
        leases_.end(lid, /*completed=*/true);
        --j.leased;
        failUnit(j, unit, req.worker_id(), "bad tile result: " + bad);
        out->set_merged(false);
        out->set_note(bad);
        return Status::OK;
    }
    if (storage_.failing())
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot record results now: {}",
                                  storage_.message()));
    leases_.end(lid, /*completed=*/true);
    --j.leased;
    if (j.units[unit].state == UnitState::Done || j.units[unit].state == UnitState::Merging ||
        farm::isTerminal(j.rec.state)) {
        ++j.rec.duplicates;
        out->set_merged(false);
        out->set_note("unit already merged: dropped");
        return Status::OK;
    }

    // Durable before acknowledged: the journal record is synced (outside the lock, so that
    // one fsync covers the records of every merge that arrives meanwhile: group commit)
    // before the tile is merged and the worker told.
    j.units[unit].state = UnitState::Merging;
    j.inflight[unit] = &req.tile_exr();
    std::shared_ptr<Journal> journal = j.journal;
    std::string ioError;
    try {
        const uint64_t ticket = journal->append(unit, req.tile_exr(), crc);
        lk.unlock();
        journal->sync(ticket);
        lk.lock();
    } catch (const std::exception& e) {
        if (!lk.owns_lock()) lk.lock();
        ioError = e.what();
    }
    j.inflight.erase(unit);
    if (!ioError.empty()) {
        storage_.failed("recording a result of " + j.rec.id, ioError);
        if (!farm::isTerminal(j.rec.state)) queueUnit(j, unit, j.units[unit].key);
        workCv_.notify_all();
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot record the result: {}", ioError));
    }
    storage_.succeeded();
    if (farm::isTerminal(j.rec.state)) {
        ++j.rec.duplicates;
        out->set_merged(false);
        out->set_note("the job ended while the result was being recorded: dropped");
        return Status::OK;
    }
    bool passCompleted = false;
    try {
        passCompleted = mergeTile(j, unit, tile, req.worker_id());
    } catch (const std::exception& e) {
        // The checks above make this unreachable; should it happen, the job ends with the
        // reason instead of waiting forever for a unit that can never be merged.
        j.rec.error = fmt::format("unit {} could not be merged: {}", unit, e.what());
        spdlog::error("job={} unit={} event=merge-failed error=\"{}\"", j.rec.id, unit, e.what());
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
        out->set_merged(false);
        out->set_note(j.rec.error);
        return Status::OK;
    }
    noteUnitTime(j, unit, req.render_seconds());
    noteMerged(j, unit, req.worker_id(), req.render_seconds());
    // What the unit cost the worker: its CPU seconds, else its wall time on every thread.
    double cpu = req.cpu_seconds();
    if (!(cpu > 0 && std::isfinite(cpu))) {
        auto w = workers_.find(req.worker_id());
        const double r = std::isfinite(req.render_seconds()) ? std::max(0.0, req.render_seconds()) : 0;
        cpu = r * double(w != workers_.end() ? std::max(1, w->second.rec.threads) : 1);
    }
    j.cpuSeconds += std::min(cpu, 1e7);
    const bool last = j.pending.empty() && j.leased == 0 && j.inflight.empty();
    if (j.log.due(j.done, passCompleted, last)) logRow(j);
    ++merges_;
    mergeSeconds_ += std::chrono::duration<double>(Clock::now() - mergeStart).count();
    spdlog::debug("job={} unit={} worker={} lease={} event=merged done={}/{}", j.rec.id, unit,
                  req.worker_id(), lid, j.done, j.units.size());
    pushEvent(j, v1::EVENT_KIND_UNIT_DONE, "", req.worker_id(), int(unit));
    out->set_merged(true);
    if (j.pending.empty() && j.leased == 0 && j.inflight.empty()) finish(j);
    return Status::OK;
}

uint64_t passSppForUnitTime(uint64_t spp, uint64_t tilePixels, uint64_t tiles,
                            double samplesPerSecond, double unitSeconds, uint32_t workersOnline) {
    const uint64_t finest = std::max<uint64_t>(1, (spp + 7) / 8);  // makePasses' default
    if (!(samplesPerSecond > 0) || !(unitSeconds > 0) || tilePixels == 0 || tiles == 0)
        return finest;
    const uint64_t minPasses =
        std::max<uint64_t>(4, (2 * uint64_t(workersOnline) + tiles - 1) / tiles);
    const uint64_t coarsest = std::max<uint64_t>(finest, spp / minPasses);
    const double want = unitSeconds * samplesPerSecond / double(tilePixels);
    if (!(want < double(coarsest))) return coarsest;
    return std::clamp<uint64_t>(uint64_t(std::llround(want)), finest, coarsest);
}

std::string Coordinator::rateKey(const v1::JobSpec& s) {
    return s.manifest().scene().digest().sha256() + "/" + s.integrator();
}

void Coordinator::noteUnitTime(const Job& j, uint32_t unit, double seconds) {
    if (!(seconds > 0) || !std::isfinite(seconds)) return;
    const UnitId id = unitId(j, unit);
    const double samples = double(j.tiles[id.tile].area()) * double(j.passes[id.pass].count());
    // Decay: the latest ~20 units count, so a worker's first unit (which also loaded the
    // scene) and a changed farm fade out.
    constexpr double kKeep = 0.95;
    if (unitRates_.size() > 10000) unitRates_.clear();  // scenes come and go; relearnt
    for (const std::string& key : {rateKey(j.rec.spec), std::string()}) {
        UnitRate& u = unitRates_[key];
        u.samples = u.samples * kKeep + samples;
        u.seconds = u.seconds * kKeep + seconds;
    }
}

bool Coordinator::mergeTile(Job& j, uint32_t unit, const WeightedTile& tile,
                            const std::string& workerId) {
    const auto [tileIdx, pass] = unitId(j, unit);
    // First, as the only step that can throw: a refused tile changes nothing.
    buffer(j).add(tile);
    j.units[unit].state = UnitState::Done;
    ++j.done;
    ++j.passDone[pass];
    ++j.mergedSinceCheckpoint;
    if (auto w = workers_.find(workerId); w != workers_.end()) ++w->second.done;
    bool passAdvanced = false;
    while (j.passesDone < j.passes.size() && j.passDone[j.passesDone] == j.tiles.size()) {
        ++j.passesDone;
        passAdvanced = true;
    }
    if (j.adaptive) {
        refine(j, tileIdx);
    } else if (passAdvanced) {
        double e = j.estimator.estimatedRelMSE();
        j.errorEstimate = std::isnan(e) ? -1.0 : e;
    }
    return passAdvanced;
}

void Coordinator::finish(Job& j) {
    j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    Image img = image(j);
    fs::path exr = resultsDir_ / (j.rec.id + ".exr"), png = resultsDir_ / (j.rec.id + ".png");
    try {
        writeExr(exr.string(), img, metadata(j, /*partial=*/false));
        writePng(png.string(), img);
        j.rec.resultExr = exr.string();
        j.rec.resultPng = png.string();
        setState(j, v1::JOB_STATE_DONE,
                 fmt::format("{} units merged, {} duplicates dropped", j.done, j.rec.duplicates));
        j.finishPending = false;
    } catch (const std::exception& e) {
        // Every unit is merged and journaled: the job waits (running) until the result can
        // be written, instead of failing for a disk that comes back.
        storage_.failed("writing the result of " + j.rec.id, e.what());
        j.finishPending = true;
    }
}

void Coordinator::retryPendingFinishes() {
    std::lock_guard<std::mutex> g(mu_);
    for (auto& [id, j] : jobs_)
        if (j->finishPending && !farm::isTerminal(j->rec.state)) finish(*j);
}

void Coordinator::queueUnit(Job& j, uint32_t u, double key) {
    j.units[u].key = key;
    j.units[u].state = UnitState::Pending;
    j.pending.insert({key, u});
}

void Coordinator::refine(Job& j, uint32_t tile) {
    ++j.tileMerged[tile];
    // Only this tile's own pixels changed much; its neighbours' estimates move a little with
    // its border splats and are refreshed at their own next merge.
    double e = j.estimator.tileRelMSE(j.tiles[tile]);
    j.tileError[tile] = std::isnan(e) ? INFINITY : e;
    j.tileReliable[tile] = j.estimator.reliable(j.tiles[tile]);
    scheduleRefinement(j);
}

void Coordinator::scheduleRefinement(Job& j) {
    const uint32_t nTiles = uint32_t(j.tiles.size()), nPasses = uint32_t(j.passes.size());
    for (uint32_t m : j.tileMerged)
        if (m < j.minPasses) return;  // targets need every tile's error

    // As in the local target-error render (worker/src/render/adaptive.cpp): tile t's error
    // falls as c_t / n_t, and the image error (area-weighted mean of tile errors) is cheapest
    // for a given number of samples when tile errors are ∝ √c_t. So t's target is
    // E·√c_t / mean(√c) and the job ends when every tile is below its target or at the cap.
    const double E = j.rec.spec.target_error();
    double sumA = 0, sumARoot = 0, sumAErr = 0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        double a = double(j.tiles[t].area());
        double n = double(j.passes[j.tileMerged[t] - 1].end);
        sumA += a;
        sumAErr += a * j.tileError[t];
        sumARoot += a * std::sqrt(std::max(j.tileError[t], 0.0) * n);
    }
    j.errorEstimate = std::isfinite(sumAErr) ? sumAErr / sumA : -1.0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        if (j.tileScheduled[t] != j.tileMerged[t] || j.tileScheduled[t] >= nPasses) continue;
        double n = double(j.passes[j.tileMerged[t] - 1].end);
        double target = sumARoot > 0 ? E * std::sqrt(j.tileError[t] * n) * sumA / sumARoot : E;
        // Below its target on an estimate that cannot be trusted yet (heavy tails, too few
        // independent groups): one more pass, as the local render does.
        if (!(j.tileError[t] > target) && j.tileReliable[t]) continue;
        // Passes the tile still needs if its error keeps falling as 1/n, at most as many as
        // it has (the estimate is noisy) and at least one.
        double more = std::ceil(double(j.tileMerged[t]) * (j.tileError[t] / target - 1.0));
        uint32_t k = uint32_t(std::clamp(more, 1.0, double(j.tileMerged[t])));
        k = std::min(k, nPasses - j.tileScheduled[t]);
        for (uint32_t q = 0; q < k; ++q)
            queueUnit(j, (j.tileScheduled[t] + q) * nTiles + t,
                      -std::max(j.tileError[t] / target, 1.0));
        j.tileScheduled[t] += k;
    }
    workCv_.notify_all();
}

Image Coordinator::image(const Job& j) const {
    // With tiles at different sample counts only the estimator's per-tile normalisation
    // keeps tile edges unbiased; a uniform job keeps the plain merge, bit-identical to a
    // local render.
    return j.adaptive ? j.estimator.resolve() : acc(j).resolve();
}

// ---- durability ------------------------------------------------------------------------

namespace {

// checkpoint.bin: magic, version, unit count, CRC-32 of everything after these 16 bytes,
// then a bit per unit (merged) and the estimator's state. Version 1 had no checksum.
constexpr uint32_t kCheckpointMagic = 0x4b435354;  // "TSCK"
constexpr uint32_t kCheckpointVersion = 2;
constexpr size_t kCheckpointHeader = 16;

}  // namespace

void Coordinator::blobStored(const Digest& d) {
    try {
        store_->saveBlob(d, farm::nowUnix());
    } catch (const std::exception& e) {
        storage_.failed("saving blob " + d.str(), e.what());
    }
}

Coordinator::Snapshot Coordinator::snapshot(Job& j) {
    Snapshot s;
    s.job = &j;
    const uint32_t n = uint32_t(j.units.size());
    s.bytes.resize(kCheckpointHeader + (n + 7) / 8);
    auto put32 = [&](size_t off, uint32_t v) { std::memcpy(&s.bytes[off], &v, 4); };
    put32(0, kCheckpointMagic);
    put32(4, kCheckpointVersion);
    put32(8, n);
    for (uint32_t u = 0; u < n; ++u)
        if (j.units[u].state == UnitState::Done)
            s.bytes[kCheckpointHeader + u / 8] |= char(1 << (u % 8));
    s.bytes += buffer(j).save();
    put32(12, Journal::checksum(s.bytes.data() + kCheckpointHeader,
                                s.bytes.size() - kCheckpointHeader));
    // Results synced to the old journal but not merged yet are not in this snapshot: the new
    // journal carries them, so the old files can go once the checkpoint is in place.
    std::vector<std::pair<uint32_t, const std::string*>> carry(j.inflight.begin(),
                                                               j.inflight.end());
    s.obsolete = j.journal->rotate(carry);
    j.lastCheckpoint = Clock::now();
    j.mergedSinceCheckpoint = 0;
    j.checkpointing = true;
    persist(j);
    return s;
}

void Coordinator::writeCheckpoint(Snapshot& s) {
    Job& j = *s.job;
    std::string error;
    try {
        Journal::writeCheckpoint(jobDir(j.rec.id), s.bytes, opts_.fsync);
    } catch (const std::exception& e) {
        error = e.what();
    }
    std::lock_guard<std::mutex> g(mu_);
    j.checkpointing = false;
    if (!error.empty()) {
        // The old journals stay, so nothing is lost; the next checkpoint tries again.
        spdlog::error("job={} event=checkpoint-failed error=\"{}\"", j.rec.id, error);
        return;
    }
    if (j.journal) {
        j.journal->retire(s.obsolete);
    } else if (farm::isTerminal(j.rec.state)) {
        std::error_code ec;
        fs::remove_all(jobDir(j.rec.id), ec);
    }
    spdlog::debug("job={} event=checkpoint bytes={}", j.rec.id, s.bytes.size());
}

void Coordinator::checkpointDue(bool all) {
    std::vector<Snapshot> todo;
    {
        std::lock_guard<std::mutex> g(mu_);
        auto now = Clock::now();
        for (auto& [id, jp] : jobs_) {
            Job& j = *jp;
            if (farm::isTerminal(j.rec.state) || !j.journal || j.checkpointing ||
                j.mergedSinceCheckpoint == 0)
                continue;
            if (all || now - j.lastCheckpoint >= opts_.checkpointEvery ||
                j.journal->bytesSinceRotate() >= opts_.checkpointJournalBytes)
                todo.push_back(snapshot(j));
        }
    }
    for (Snapshot& s : todo) writeCheckpoint(s);
}

void Coordinator::flush() {
    writePartials();
    checkpointDue(true);
}

void Coordinator::recover() {
    std::vector<JobRecord> recs = store_->loadJobs();
    for (JobRecord& r : recs) {
        auto job = std::make_unique<Job>();
        Job& j = *job;
        j.rec = std::move(r);
        j.order = j.rec.seq;
        nextJob_ = std::max(nextJob_, j.order + 1);
        try {
            setupUnits(j, std::numeric_limits<uint64_t>::max());
        } catch (const Error& e) {
            spdlog::error("job={} event=unrecoverable error=\"{}\"", j.rec.id, e.what());
            continue;
        }
        j.renderSeconds = j.rec.renderSeconds;
        j.errorEstimate = j.rec.errorEstimate;
        if (farm::isTerminal(j.rec.state)) {
            // Listed with its record; its units count as they ended.
            j.estimator = ErrorEstimator();
            if (j.rec.state == v1::JOB_STATE_DONE) j.done = uint32_t(j.units.size());
            jobs_[j.rec.id] = std::move(job);
            continue;
        }
        try {
            resume(j);
        } catch (const std::exception& e) {
            j.rec.error = fmt::format("cannot resume after a restart: {}", e.what());
            spdlog::error("job={} event=resume-failed error=\"{}\"", j.rec.id, e.what());
            jobs_[j.rec.id] = std::move(job);
            setState(*jobs_[j.rec.id], v1::JOB_STATE_FAILED, jobs_[j.rec.id]->rec.error);
            continue;
        }
        Job* jp = job.get();
        jobs_[j.rec.id] = std::move(job);
        if (jp->pending.empty() && jp->leased == 0) finish(*jp);
    }
}

void Coordinator::resume(Job& j) {
    const fs::path dir = jobDir(j.rec.id);
    const uint32_t n = uint32_t(j.units.size()), nTiles = uint32_t(j.tiles.size());
    uint32_t fromCheckpoint = 0;
    std::string cp = Journal::readCheckpoint(dir);
    if (!cp.empty()) {
        // A checkpoint that is not intact is not used: its units are rendered again (the
        // journals it covered are gone), never merged from damaged bytes.
        std::string bad;
        uint32_t magic = 0, version = 0, units = 0, crc = 0;
        const size_t header = cp.size() >= 8 && cp.compare(4, 4, "\1\0\0\0", 4) == 0
                                  ? 12
                                  : kCheckpointHeader;
        if (cp.size() >= header) {
            std::memcpy(&magic, &cp[0], 4);
            std::memcpy(&version, &cp[4], 4);
            std::memcpy(&units, &cp[8], 4);
            if (header == kCheckpointHeader) std::memcpy(&crc, &cp[12], 4);
        }
        if (magic != kCheckpointMagic || (version != 1 && version != kCheckpointVersion))
            bad = "it is not a checkpoint of this version";
        else if (units != n || cp.size() < header + (n + 7) / 8)
            bad = fmt::format("it holds {} units where the job has {}", units, n);
        else if (version == kCheckpointVersion &&
                 Journal::checksum(cp.data() + header, cp.size() - header) != crc)
            bad = "its checksum does not match (the file was damaged)";
        if (version == 1 && bad.empty())
            spdlog::warn("job={} event=checkpoint-unverified: written by an older version "
                         "without a checksum",
                         j.rec.id);
        if (bad.empty()) {
            try {
                j.estimator.load(cp.substr(header + (n + 7) / 8));
                if (j.estimator.width() != j.rec.spec.width() ||
                    j.estimator.height() != j.rec.spec.height())
                    bad = "it is of another image size";
            } catch (const Error& e) {
                bad = e.what();
            }
        }
        if (bad.empty()) {
            for (uint32_t u = 0; u < n; ++u)
                if (cp[header + u / 8] & char(1 << (u % 8))) {
                    j.units[u].state = UnitState::Done;
                    ++fromCheckpoint;
                }
        } else {
            j.estimator = ErrorEstimator();
            spdlog::warn("job={} event=checkpoint-discarded file={} error=\"{}\": the units it "
                         "held are rendered again",
                         j.rec.id, (dir / "checkpoint.bin").string(), bad);
        }
    }
    uint32_t replayed = 0, skipped = 0;
    const Journal::ReplayStats replay = Journal::replay(dir, [&](uint32_t u, std::string bytes) {
        if (u >= n || j.units[u].state == UnitState::Done) {
            ++skipped;  // also the carried copies of records the checkpoint already holds
            return;
        }
        WeightedTile t;
        try {
            t = decodeTileExr(bytes);
        } catch (const Error& e) {
            spdlog::warn("job={} unit={} event=journal-record-dropped error=\"{}\"", j.rec.id, u,
                         e.what());
            return;
        }
        if (std::string bad = checkTileResult(contract(j, u), t); !bad.empty()) {
            spdlog::warn("job={} unit={} event=journal-record-dropped error=\"{}\"", j.rec.id, u, bad);
            return;
        }
        buffer(j).add(t);
        j.units[u].state = UnitState::Done;
        ++replayed;
        spdlog::debug("job={} unit={} event=replayed", j.rec.id, u);
    });
    // Counters, passes and (target-error jobs) per-tile progress from the merged set.
    for (uint32_t u = 0; u < n; ++u) {
        if (j.units[u].state != UnitState::Done) continue;
        ++j.done;
        const UnitId id = UnitId::of(u, nTiles);
        ++j.passDone[id.pass];
        if (j.adaptive) ++j.tileMerged[id.tile];
    }
    while (j.passesDone < j.passes.size() && j.passDone[j.passesDone] == nTiles) ++j.passesDone;
    for (auto& [u, a] : store_->loadUnitAttempts(j.rec.id))
        if (u < n) j.units[u].attempts = a;
    if (!j.adaptive) {
        for (uint32_t u = 0; u < n; ++u)
            if (j.units[u].state != UnitState::Done) j.pending.insert({0.0, u});
        if (j.passesDone >= 2) {
            double e = j.estimator.estimatedRelMSE();
            j.errorEstimate = std::isnan(e) ? -1.0 : e;
        }
    } else {
        // Every tile gets back the passes it was given below its highest merged one (units in
        // flight at the crash), and at least the minimum; the targets then decide the rest.
        for (uint32_t t = 0; t < nTiles; ++t) {
            uint32_t upTo = j.minPasses;
            for (uint32_t p = 0; p < j.passes.size(); ++p)
                if (j.units[p * nTiles + t].state == UnitState::Done) upTo = std::max(upTo, p + 1);
            for (uint32_t p = 0; p < upTo; ++p)
                if (j.units[p * nTiles + t].state != UnitState::Done)
                    queueUnit(j, p * nTiles + t, 0.0);
            j.tileScheduled[t] = upTo;
            double e = j.estimator.tileRelMSE(j.tiles[t]);
            j.tileError[t] = std::isnan(e) ? INFINITY : e;
            j.tileReliable[t] = j.estimator.reliable(j.tiles[t]);
        }
        scheduleRefinement(j);
    }
    j.journal = std::make_shared<Journal>(dir, opts_.fsync);
    if (opts_.syncFunction) j.journal->setSyncFunctionForTesting(opts_.syncFunction);
    openLog(j);
    reloadReference(j);
    j.mergedSinceCheckpoint = replayed;  // folds the replayed journals at the next checkpoint
    j.lastCheckpoint = Clock::now() - opts_.checkpointEvery;
    // The job's time goes on from the later of its record and its log (the record is
    // saved less often), so that the log's seconds never go back.
    const double ranFor = std::max(j.rec.renderSeconds,
                                   j.log.rows().empty() ? 0.0 : j.log.rows().back().seconds);
    j.startedSteady = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(ranFor));
    spdlog::info("job={} event=resumed state={} merged={} from_checkpoint={} replayed={} "
                 "skipped={} torn={} damaged={} pending={}",
                 j.rec.id, farm::stateName(j.rec.state), j.done, fromCheckpoint, replayed, skipped,
                 replay.tornTails, replay.damaged, j.pending.size());
    // A torn tail is what a crash leaves (that record was never acknowledged); damage before
    // intact records means acknowledged merges were lost and are rendered again.
    if (replay.damaged > 0)
        spdlog::warn("job={} event=journal-damaged stretches={} bytes_skipped={}: the merges "
                     "recorded there are lost; {} units of the job are rendered again",
                     j.rec.id, replay.damaged, replay.bytesSkipped, j.pending.size());
    pushEvent(j, v1::EVENT_KIND_STATE, "resumed after a coordinator restart");
}

// ---- Dashboard and metrics (issue 10) ----

bool Coordinator::isOnline(const Worker& w) const {
    // The same rule as listWorkers.
    auto offline = std::max(opts_.leaseTtl * 3, std::chrono::milliseconds(10000));
    return !w.stopped && Clock::now() - w.lastSeen < offline;
}

Status Coordinator::setPriority(const std::string& id, int priority, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    if (farm::isTerminal(j->rec.state))
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: its priority no longer matters", id,
                                  farm::stateName(j->rec.state)));
    if (j->rec.spec.priority() != priority) {
        spdlog::info("job={} event=priority from={} to={}", id, j->rec.spec.priority(), priority);
        j->rec.spec.set_priority(priority);
        persist(*j);
        // Idle long polls re-run assign with the new order.
        workCv_.notify_all();
    }
    fillInfo(*j, out);
    return Status::OK;
}

Status Coordinator::preview(const std::string& id, float exposure, std::string* png,
                            uint64_t* sppReached) {
    std::lock_guard<std::mutex> one(resolveMu_);
    Image img;
    std::string exr;
    {
        std::unique_lock<std::mutex> g(mu_);
        awaitPartial(g, id);
        Job* j = findJob(id);
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
        *sppReached = j->passesDone ? j->passes[j->passesDone - 1].end : 0;
        if (farm::isTerminal(j->rec.state)) {
            if (j->rec.resultExr.empty())
                return Status(StatusCode::FAILED_PRECONDITION,
                              fmt::format("job {} is {} and nothing of it was merged", id,
                                          farm::stateName(j->rec.state)));
            exr = j->rec.resultExr;
        } else {
            img = hasBuffer(*j) ? image(*j) : Image(j->rec.spec.width(), j->rec.spec.height());
        }
    }
    try {
        if (!exr.empty()) img = readExr(exr);
        *png = encodePng(img, exposure);
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

Status Coordinator::tileStats(const std::string& id, std::vector<TileStat>* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    out->clear();
    out->reserve(j->tiles.size());
    const size_t nTiles = j->tiles.size();
    for (size_t ti = 0; ti < nTiles; ++ti) {
        const Rect& r = j->tiles[ti];
        TileStat t;
        t.rect = r;
        for (size_t p = 0; p < j->passes.size(); ++p) {
            if (j->units[p * nTiles + ti].state != UnitState::Done) continue;
            t.spp += j->passes[p].end - j->passes[p].begin;
            ++t.passes;
        }
        if (t.passes >= 2) {
            // A done job's estimator is freed: target-error jobs still have each tile's last
            // estimate, uniform ones only the image's.
            double e = hasBuffer(*j) ? j->estimator.tileRelMSE(r)
                       : ti < j->tileError.size() ? j->tileError[ti]
                                                   : NAN;
            t.relMse = std::isfinite(e) ? e : -1.0;
        }
        out->push_back(t);
    }
    return Status::OK;
}

std::map<std::string, std::vector<std::string>> Coordinator::blocklists() {
    std::lock_guard<std::mutex> g(mu_);
    std::map<std::string, std::vector<std::string>> out;
    for (auto& [id, j] : jobs_)
        for (auto& [worker, failures] : j->rec.workerFailures)
            if (failures >= opts_.blocklistAfter) out[worker].push_back(id);
    return out;
}

Coordinator::Metrics Coordinator::metrics() {
    std::lock_guard<std::mutex> g(mu_);
    Metrics m;
    for (auto& [id, jp] : jobs_) {
        const Job& j = *jp;
        ++m.jobsByState[j.rec.state];
        m.unitsDone += j.done;
        m.unitsLeased += j.leased;
        m.unitsPending += j.pending.size();
        m.duplicatesDropped += j.rec.duplicates;
        m.failedAttempts += j.rec.failedAttempts;
        // A done job's buffer is freed; its record keeps the count.
        m.invalidSamples += hasBuffer(j) ? acc(j).invalidSamples() : j.rec.invalidSamples;
    }
    m.leasesActive = leases_.activeCount();
    m.leaseExpiries = leaseExpiries_;
    m.workersRegistered = workers_.size();
    for (auto& [id, w] : workers_) m.workersOnline += isOnline(w) ? 1 : 0;
    m.merges = merges_;
    m.mergeSeconds = mergeSeconds_;
    m.tileBytesReceived = tileBytes_;
    m.storageFailing = storage_.failing();
    m.storageErrors = storage_.errors();
    m.bufferBytesReserved = memoryReserved();
    m.bufferBytesLimit = opts_.limits.maxMemory;
    return m;
}

}  // namespace tessera::coord
