#include "coordinator.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "random_id.h"
#include "tessera/error.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

Coordinator::Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store)
    : opts_(std::move(opts)),
      store_(std::move(store)),
      blobs_(opts_.stateDir / "blobs"),
      resultsDir_(opts_.stateDir / "results"),
      tmpDir_(opts_.stateDir / "tmp"),
      jobsDir_(opts_.stateDir / "jobs"),
      leases_(std::max(opts_.endedLeaseKeep, opts_.leaseTtl * 4), opts_.maxEndedLeases),
      // Seen within three lease periods (and at least ten seconds): the listing's rule.
      workers_(std::max(opts_.leaseTtl * 3, std::chrono::milliseconds(10000))) {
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
    // A restart applies the retention to what it recovered, and removes what no job owns.
    applyRetention();
    sweepStateFolder();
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
                applyRetention();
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

Status Coordinator::submit(const v1::JobSpec& specIn, std::string* jobId,
                           const std::string& client) {
    v1::JobSpec spec = specIn;
    const Limits& lim = opts_.limits;
    // Before its blobs are looked at, until it is recorded: garbage collection spares them.
    const std::shared_ptr<void> pinned = pinBlobsOf(spec);
    if (Status st = checkSpec(spec, lim, [this](const Digest& d) { return blobs_.has(d); });
        !st.ok())
        return st;
    bool sized = false;
    if (spec.pass_spp() == 0 && spec.target_error() == 0 && opts_.unitSeconds > 0) {
        const uint64_t side = uint64_t(spec.tile_size());
        const uint64_t tiles = ((uint64_t(spec.width()) + side - 1) / side) *
                               ((uint64_t(spec.height()) + side - 1) / side);
        std::lock_guard<std::mutex> g(mu_);
        if (const double rate = unitRates_.rate(rateKey(spec)); rate > 0) {
            spec.set_pass_spp(passSppForUnitTime(spec.spp(), side * side, tiles, rate,
                                                 opts_.unitSeconds, workers_.onlineCount()));
            sized = true;
        }
    }

    auto job = std::make_unique<Job>();
    job->rec.spec = std::move(spec);
    job->memoryBytes = jobMemoryBytes(job->rec.spec);
    try {
        job->units = UnitBook(unitLayoutOf(job->rec.spec), opts_.maxUnitsPerJob);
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
    job->units.scheduleInitial();

    std::lock_guard<std::mutex> g(mu_);
    if (const uint32_t active = jobs_.activeOf(client); active >= lim.maxActiveJobsPerClient)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("{} jobs of this client are queued or running; the limit is {} "
                                  "(--max-jobs-per-client): wait for one to finish",
                                  active, lim.maxActiveJobsPerClient));
    if (const uint64_t reserved = jobs_.memoryReserved();
        reserved + job->memoryBytes > lim.maxMemory)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("the job needs {:.2f} GiB of merge buffers and the queued and "
                                  "running jobs hold {:.2f} GiB of the {:.2f} GiB all jobs may use "
                                  "(--max-memory): wait for a job to finish",
                                  double(job->memoryBytes) / double(1 << 30),
                                  double(reserved) / double(1 << 30),
                                  double(lim.maxMemory) / double(1 << 30)));
    if (storage_.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot write its state folder: {}", storage_.message()));
    job->rec.client = client;
    job->order = jobs_.nextOrder();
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
    jobs_.add(std::move(job));
    spdlog::info(
        "job={} event=submitted name={} size={}x{} spp={} tiles={} passes={} "
        "pass_spp={}{} priority={} buffer_mib={:.1f}",
        j.rec.id, j.rec.spec.name(), j.rec.spec.width(), j.rec.spec.height(), j.rec.spec.spp(),
        j.units.tileCount(), j.units.passCount(),
        j.units.passCount() ? j.units.passes()[0].count() : 0,
        sized ? " (sized to --unit-seconds)" : "", j.rec.spec.priority(),
        double(j.memoryBytes) / double(1 << 20));
    setState(j, v1::JOB_STATE_QUEUED, "submitted");
    workCv_.notify_all();
    return Status::OK;
}

ErrorEstimator& Coordinator::buffer(Job& j) {
    if (!j.hasBuffer()) j.estimator.reset(j.rec.spec.width(), j.rec.spec.height());
    return j.estimator;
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
        if (j.rec.startedUnix > 0 && !j.renderEnded)
            j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
        j.renderEnded = true;
    }
    if (farm::isTerminal(s)) {
        // A done job is served from its result files, a failed or cancelled one from the
        // partial image written here: no ended job holds merge buffers.
        if (j.hasBuffer()) {
            j.rec.invalidSamples = j.acc().invalidSamples();
            j.rec.samplesTotal = j.acc().totalSamples();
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
    if (!j.hasBuffer() || j.units.done() == 0) return;
    // Resolving and writing a large image takes seconds: the checkpointer thread does it
    // without the lock (writePartials); the buffers go with it.
    Partial p;
    p.jobId = j.rec.id;
    p.adaptive = j.units.adaptive();
    p.meta = j.metadata(/*partial=*/true);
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
            writeExr(exr.string(),
                     p.adaptive ? p.estimator.resolve() : p.estimator.accumulator().resolve(),
                     p.meta);
        } catch (const std::exception& e) {
            error = e.what();
        }
        p.estimator = ErrorEstimator();
        std::lock_guard<std::mutex> g(mu_);
        Job* j = jobs_.find(p.jobId);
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
    for (Job* j = jobs_.find(id); j && j->partialPending; j = jobs_.find(id)) {
        if (partialCv_.wait_for(lk, std::chrono::seconds(60)) == std::cv_status::timeout) break;
    }
}

void Coordinator::persist(Job& j) {
    if (j.hasBuffer()) {
        j.rec.invalidSamples = j.acc().invalidSamples();
        j.rec.samplesTotal = j.acc().totalSamples();
    }
    j.rec.errorEstimate = j.errorEstimate;
    if (j.rec.state == v1::JOB_STATE_RUNNING || farm::isTerminal(j.rec.state))
        j.rec.renderSeconds = j.seconds();
    try {
        store_->saveJob(j.rec);
    } catch (const std::exception& e) {
        // The job goes on in memory; its record is retried at the next save.
        storage_.failed("saving job " + j.rec.id, e.what());
    }
}

void Coordinator::revokeLeasesOf(Job& j) {
    leases_.endIf([&](const Lease& l) { return l.jobId == j.rec.id; },
                  [&](const Lease& l) {
                      spdlog::info("job={} unit={} worker={} lease={} event=revoked", j.rec.id,
                                   l.unit, l.workerId, l.id);
                  });
    j.units.stopAll();
}

Status Coordinator::cancel(const std::string& id, v1::JobState* state) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = jobs_.find(id);
    if (!j) return unknownJob(id);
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
    Job* j = jobs_.find(id);
    if (!j) return unknownJob(id);
    for (;;) {
        if (j->events.hasAfter(after)) {
            j->events.since(after, out);
            *ended = farm::isTerminal(j->rec.state);
            return Status::OK;
        }
        if (farm::isTerminal(j->rec.state)) {
            *ended = true;
            return Status::OK;
        }
        if (stopping_) return Status(StatusCode::UNAVAILABLE, "the coordinator is stopping");
        if (eventCv_.wait_until(lk, until) == std::cv_status::timeout) return Status::OK;
        j = jobs_.find(id);  // it may have been deleted meanwhile
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("job '{}' was deleted", id));
    }
}

Status Coordinator::registerWorker(const v1::RegisterWorkerRequest& req,
                                   v1::RegisterWorkerReply* r) {
    for (auto [text, what] :
         {std::pair{&req.name(), "worker name"}, std::pair{&req.version(), "worker version"}})
        if (std::string bad = checkText(*text, kMaxIdentifierBytes, what); !bad.empty())
            return Status(StatusCode::INVALID_ARGUMENT, bad);
    Worker w;  // a copy: its record is saved after the lock
    w.rec.name = req.name();
    w.rec.threads = req.threads();
    w.rec.memoryBytes = req.memory_bytes();
    w.rec.version = req.version();
    // The id names the worker in every later call: a random part keeps other workers from
    // acting in its name.
    const std::string secret = randomHex(8);
    {
        std::lock_guard<std::mutex> g(mu_);
        w.rec.id = fmt::format("w-{}-{}-{}", instance_, nextWorker_++, secret);
        if (w.rec.name.empty()) w.rec.name = w.rec.id;
        workers_.add(w.rec);
    }
    // This run reads its own map, not the database: the record is written without the lock,
    // which a fleet registering at once would otherwise hold for a database write each.
    try {
        store_->saveWorker(w.rec);
    } catch (const std::exception& e) {
        storage_.failed("saving a worker", e.what());
    }
    spdlog::info("worker={} event=registered name={} threads={} version={}", w.rec.id, w.rec.name,
                 w.rec.threads, w.rec.version);
    r->set_worker_id(w.rec.id);
    r->set_lease_ttl_ms(uint32_t(opts_.leaseTtl.count()));
    r->set_heartbeat_interval_ms(uint32_t(std::max<int64_t>(10, opts_.leaseTtl.count() / 3)));
    r->set_max_results_per_call(kMaxResultsPerCall);
    return Status::OK;
}

Status Coordinator::lease(const std::string& workerId, std::chrono::milliseconds wait,
                          v1::LeaseWorkReply* out, uint32_t maxUnits) {
    std::unique_lock<std::mutex> lk(mu_);
    auto until = Clock::now() + std::min(wait, std::chrono::milliseconds(30000));
    for (;;) {
        if (!workers_.touch(workerId))
            return Status(StatusCode::NOT_FOUND,
                          fmt::format("unknown worker '{}': register again", workerId));
        // While results cannot be recorded, rendering more would only waste the workers:
        // they wait here until the state folder takes writes again.
        if (!storage_.failing() && grant(workerId, maxUnits, out) > 0) return Status::OK;
        if (stopping_ || workCv_.wait_until(lk, until) == std::cv_status::timeout) {
            out->set_has_work(false);
            return Status::OK;
        }
    }
}

Status Coordinator::heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatReply* out) {
    constexpr int kMaxLeasesPerHeartbeat = int(kMaxLeasesPerWorker);
    if (req.lease_ids_size() > kMaxLeasesPerHeartbeat)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a heartbeat names at most {} leases, not {}",
                                  kMaxLeasesPerHeartbeat, req.lease_ids_size()));
    std::lock_guard<std::mutex> g(mu_);
    if (!workers_.touch(req.worker_id()))
        return Status(StatusCode::NOT_FOUND,
                      fmt::format("unknown worker '{}': register again", req.worker_id()));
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
                      if (Job* j = jobs_.find(l.jobId)) j->units.giveBack(l.unit);
                      spdlog::warn(
                          "job={} unit={} worker={} lease={} event=lease-expired "
                          "requeued",
                          l.jobId, l.unit, l.workerId, l.id);
                      any = true;
                      ++leaseExpiries_;
                  },
                  now);
    if (any) workCv_.notify_all();
}

void Coordinator::blobStored(const Digest& d) {
    try {
        store_->saveBlob(d, farm::nowUnix());
    } catch (const std::exception& e) {
        storage_.failed("saving blob " + d.str(), e.what());
    }
}

Status Coordinator::setPriority(const std::string& id, int priority, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = jobs_.find(id);
    if (!j) return unknownJob(id);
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
    j->describe(storage_.message(), out);
    return Status::OK;
}

}  // namespace tessera::coord
