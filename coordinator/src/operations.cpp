// Job and worker control for operators (operations.h).
#include "operations.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <thread>

#include "job_log_ops.h"
#include "lifecycle.h"
#include "retention.h"
#include "scheduler.h"
#include "spec_check.h"
#include "tessera/error.h"
#include "views.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

Status Operations::retry(const std::string& id, v1::JobInfo* out) {
    Job* jp = s_.jobs.find(id);
    if (!jp) return unknownJob(id);
    Job& j = *jp;
    if (j.rec.state != v1::JOB_STATE_FAILED && j.rec.state != v1::JOB_STATE_CANCELLED)
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: only a failed or cancelled job can be retried", id,
                                  farm::stateName(j.rec.state)));
    if (j.checkpointing)
        return Status(StatusCode::UNAVAILABLE,
                      "the job's last checkpoint is being written: "
                      "try again in a moment");
    // Back in the queue, it holds merge memory again: the submission limit applies.
    if (Status st = life_.admitMemory(j.memoryBytes); !st.ok()) return st;
    if (s_.storage.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot write its state folder: {}", s_.storage.message()));
    if (Status st; !life_.openJournal(j, &st)) return st;
    // An ended job keeps no merge buffers (only its partial image): it starts over, and its
    // units get their attempts back.
    const std::vector<uint32_t> attempted = j.units.attempted();
    j.units.restart();
    j.training.reset();
    j.startTraining();
    j.errorEstimate = -1;
    j.estimateReliability = v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES;
    j.estimates = TileEstimates();
    j.renderSeconds = 0;
    j.renderEnded = false;
    j.failures.clear();
    j.unitWorkers.clear();
    j.unitWorkerIndex.clear();
    for (uint32_t u : attempted) {
        try {
            s_.store->saveUnitAttempts(j.rec.id, u, 0);
        } catch (const std::exception& e) {
            s_.storage.failed("saving unit attempts of " + j.rec.id, e.what());
        }
    }
    for (const std::string& f : {j.rec.resultExr, j.rec.resultPng})
        if (!f.empty()) {
            std::error_code ec;
            fs::remove(f, ec);
        }
    // Its convergence log starts over too, with the reference (dropped when the job ended).
    {
        std::error_code ec;
        fs::remove(s_.logPath(j.rec.id), ec);
    }
    j.cpuSeconds = 0;
    logs_.reloadReference(j);
    logs_.openLog(j);
    j.rec.error.clear();
    j.rec.resultExr.clear();
    j.rec.resultPng.clear();
    j.rec.startedUnix = j.rec.finishedUnix = 0;
    j.rec.invalidSamples = j.rec.samplesTotal = 0;
    j.mergedSinceCheckpoint = 0;
    j.lastCheckpoint = Clock::now();
    j.finishPending = false;
    spdlog::info("job={} event=retried units={}", id, j.units.pendingCount());
    life_.setState(j, v1::JOB_STATE_QUEUED, "retried by the client: it starts over");
    s_.workCv.notify_all();
    j.describe(s_.storage.message(), out);
    return Status::OK;
}

Status Operations::pause(const std::string& id, v1::JobInfo* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    const v1::JobState st = j->rec.state;
    if (farm::isTerminal(st))
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: it has ended, there is nothing to pause", id,
                                  farm::stateName(st)));
    if (st != v1::JOB_STATE_PAUSED) {
        // Its render time stops while it is paused.
        j->renderSeconds = j->seconds();
        life_.setState(*j, v1::JOB_STATE_PAUSED,
                       fmt::format("paused by the client: no more units are leased, the {} out "
                                   "are merged when they come back",
                                   j->units.leased()));
    }
    j->describe(s_.storage.message(), out);
    return Status::OK;
}

Status Operations::resume(const std::string& id, v1::JobInfo* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    const v1::JobState st = j->rec.state;
    if (farm::isTerminal(st))
        return Status(
            StatusCode::FAILED_PRECONDITION,
            fmt::format(
                "job {} is {}: it has ended, there is nothing to resume{}", id, farm::stateName(st),
                st == v1::JOB_STATE_DONE ? " (extend adds samples)" : " (retry starts it over)"));
    if (st == v1::JOB_STATE_PAUSED) {
        // Back to where it was: running once a unit of it was leased.
        life_.setState(*j, j->rec.startedUnix > 0 ? v1::JOB_STATE_RUNNING : v1::JOB_STATE_QUEUED,
                       "resumed by the client");
        s_.workCv.notify_all();
        // A paused job is never failed for want of a worker: it is, if need be, now.
        sched_.reevaluateTakers("it was resumed");
    }
    j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    j->describe(s_.storage.message(), out);
    return Status::OK;
}

Status Operations::extendedSpec(const Job& j, uint64_t spp, double target, v1::JobSpec* out) const {
    const v1::JobSpec& cur = j.rec.spec;
    const std::string& id = j.rec.id;
    if (j.rec.state == v1::JOB_STATE_FAILED || j.rec.state == v1::JOB_STATE_CANCELLED)
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: it kept no merge buffers to add to; `tessera "
                                  "retry {}` starts it over, with the spp it has, then extend it",
                                  id, farm::stateName(j.rec.state), id));
    if (spp != 0 && spp < cur.spp())
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("job {} has {} spp already: extend raises it, --spp is the new "
                                  "total",
                                  id, cur.spp()));
    if (spp > s_.opts.limits.maxSpp)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("{} samples per pixel asked; the limit is {} (--max-spp)", spp,
                                  s_.opts.limits.maxSpp));
    if (target != 0) {
        if (cur.target_error() <= 0)
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("job {} renders {} spp everywhere: only a job submitted with "
                                      "--target-error takes a new target (use --spp)",
                                      id, cur.spp()));
        if (!(target > 0) || !(target < cur.target_error()))
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("the new target error must be positive and below the "
                                      "job's, {}",
                                      cur.target_error()));
    }
    *out = cur;
    if (spp > cur.spp()) {
        // Passes of the size it has, from where it is: its units keep their ids.
        if (out->pass_spp() == 0) out->set_pass_spp(j.units.passes()[0].count());
        out->add_earlier_spp(cur.spp());
        out->set_spp(spp);
    }
    if (target != 0) out->set_target_error(target);
    return Status::OK;
}

Status Operations::extend(std::unique_lock<std::mutex>& lk, const std::string& id, uint64_t spp,
                          double target, v1::JobInfo* out) {
    // Its result (or a done job's merge state) being written holds it: within a moment.
    for (Job* w = s_.jobs.find(id); w && w->writingResult; w = s_.jobs.find(id))
        s_.partialCv.wait_for(lk, std::chrono::milliseconds(20));
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    v1::JobSpec spec;
    if (Status st = extendedSpec(*j, spp, target, &spec); !st.ok()) return st;
    if (spec.SerializeAsString() == j->rec.spec.SerializeAsString()) {
        j->describe(s_.storage.message(), out);
        return Status::OK;
    }
    UnitBook grown = j->units;
    try {
        grown.extend(unitLayoutOf(spec), s_.opts.maxUnitsPerJob);
    } catch (const Error& e) {
        return Status(StatusCode::INVALID_ARGUMENT, e.what());
    }
    const bool wasDone = j->rec.state == v1::JOB_STATE_DONE;
    if (s_.storage.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot write its state folder: {}", s_.storage.message()));
    job::JobImage state;
    if (wasDone) {
        // Rendering again, it holds merge memory and counts as one of its client's jobs.
        const Limits& lim = s_.opts.limits;
        if (const uint32_t active = s_.jobs.activeOf(j->rec.client);
            active >= lim.maxActiveJobsPerClient)
            return Status(StatusCode::RESOURCE_EXHAUSTED,
                          fmt::format("{} jobs of this client are queued, running or paused; the "
                                      "limit is {} (--max-jobs-per-client): wait for one to finish",
                                      active, lim.maxActiveJobsPerClient));
        if (Status st = life_.admitMemory(jobMemoryBytes(spec)); !st.ok()) return st;
        if (Status st = life_.reopen(lk, id, &state); !st.ok()) return st;
        j = s_.jobs.find(id);
        if (!j || j->rec.state != v1::JOB_STATE_DONE)
            return Status(StatusCode::ABORTED,
                          fmt::format("job {} changed while it was being extended: try again", id));
    }
    try {
        // Before anything changes: after a restart the job has the passes its record says.
        s_.store->saveJobSpec(id, spec);
    } catch (const std::exception& e) {
        s_.storage.failed("saving job " + id, e.what());
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot write its state folder: {}", e.what()));
    }
    const uint64_t before = j->rec.spec.spp();
    const double targetBefore = j->rec.spec.target_error();
    j->rec.spec = std::move(spec);
    j->memoryBytes = jobMemoryBytes(j->rec.spec);
    j->units = std::move(grown);
    // A job reopened after it ended trains again, for the guide its first samples had.
    j->startTraining();
    j->finishPending = false;
    j->historyUnsaved = true;  // of its new unit count
    if (wasDone) {
        Status st;
        if (!life_.openJournal(*j, &st)) return st;
        j->merged = std::move(state);
        j->estimates = TileEstimates();
        j->renderEnded = false;
        j->rec.finishedUnix = 0;
        j->mergedSinceCheckpoint = 0;
        j->lastCheckpoint = Clock::now();
        logs_.reloadReference(*j);
        logs_.openLog(*j);
    }
    const std::string what =
        j->rec.spec.spp() != before
            ? fmt::format("extended by the client from {} to {} spp", before, j->rec.spec.spp())
            : fmt::format("extended by the client: target error {} (was {})",
                          j->rec.spec.target_error(), targetBefore);
    spdlog::info("job={} event=extended spp={} target_error={} passes={} pending={}", id,
                 j->rec.spec.spp(), j->rec.spec.target_error(), j->units.passCount(),
                 j->units.pendingCount());
    if (wasDone)
        life_.setState(*j, v1::JOB_STATE_QUEUED, what);
    else
        life_.pushEvent(*j, v1::EVENT_KIND_STATE, what);
    life_.persist(*j);
    if (j->units.adaptive()) sched_.scheduleRefinement(*j);
    s_.workCv.notify_all();
    j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    j->describe(s_.storage.message(), out);
    return Status::OK;
}

Status Operations::remove(std::unique_lock<std::mutex>& lk, const std::string& id,
                          v1::JobState* before) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    *before = j->rec.state;
    if (!farm::isTerminal(j->rec.state)) {
        life_.revokeLeasesOf(*j);
        life_.setState(*j, v1::JOB_STATE_CANCELLED, "cancelled to be deleted");
    }
    // A result being synced or a checkpoint being written holds the job's files without the
    // lock: both end within an fsync.
    for (;;) {
        j = s_.jobs.find(id);
        if (!j) return unknownJob(id);  // deleted by a concurrent call
        if (*j->syncing == 0 && !j->checkpointing && !j->writingResult) break;
        lk.unlock();
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        lk.lock();
    }
    std::vector<fs::path> files{s_.jobDir(id)};
    if (!j->rec.resultExr.empty()) files.emplace_back(j->rec.resultExr);
    if (!j->rec.resultPng.empty()) files.emplace_back(j->rec.resultPng);
    files.push_back(s_.logPath(id));
    try {
        s_.store->deleteJob(id);
    } catch (const Error& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    s_.jobs.erase(id);
    spdlog::info("job={} event=deleted was={}", id, farm::stateName(*before));
    // Watchers wake up and find the job gone.
    events_.erase(id);
    lk.unlock();
    for (const auto& f : files) {
        std::error_code ec;
        fs::remove_all(f, ec);
    }
    lk.lock();
    return Status::OK;
}

Status Operations::setWorkerMode(const std::string& worker, v1::WorkerMode mode,
                                 std::vector<v1::WorkerInfo>* out) {
    std::string name;
    // Every worker of that name follows, whichever was named.
    const std::vector<std::string> ids =
        fleet_.change([&](WorkerRegistry& workers, const LeaseTable&) {
            std::vector<std::string> named = workers.match(worker);
            if (named.empty()) return named;
            name = workers.nameOf(named.front());
            workers.setMode(name, mode);
            return workers.match(name);
        });
    if (ids.empty())
        return Status(StatusCode::NOT_FOUND, fmt::format("no worker with id or name '{}'", worker));
    if (mode == v1::WORKER_MODE_DISABLED)
        for (const auto& id : ids) sched_.requeueLeasesOf(id, "disabled");
    spdlog::info("worker={} event=mode mode={}", name, v1::WorkerMode_Name(mode));
    // The jobs it was the last to be able to take fail now, with why.
    if (mode != v1::WORKER_MODE_ACTIVE)
        sched_.reevaluateTakers(fmt::format("worker {} {}", name,
                                            mode == v1::WORKER_MODE_DISABLED ? "was disabled"
                                            : mode == v1::WORKER_MODE_DRAIN  ? "is draining"
                                                                             : "takes no work"));
    views_.describeWorkers(ids, out);
    s_.workCv.notify_all();
    return Status::OK;
}

Status Operations::clearBlocklist(const std::string& worker, const std::string& jobId,
                                  std::vector<std::string>* cleared) {
    const std::vector<std::string> ids = fleet_.read(
        [&](const WorkerRegistry& workers, const LeaseTable&) { return workers.match(worker); });
    if (ids.empty())
        return Status(StatusCode::NOT_FOUND, fmt::format("no worker with id or name '{}'", worker));
    if (!jobId.empty() && !s_.jobs.find(jobId)) return unknownJob(jobId);
    for (auto& [jid, jp] : s_.jobs.all()) {
        if (!jobId.empty() && jid != jobId) continue;
        bool any = false, was = false;
        for (const auto& id : ids) {
            auto f = jp->rec.workerFailures.find(id);
            if (f == jp->rec.workerFailures.end()) continue;
            was |= f->second >= s_.opts.blocklistAfter;
            jp->rec.workerFailures.erase(f);
            any = true;
        }
        if (was) cleared->push_back(jid);
        if (any) life_.persist(*jp);
    }
    spdlog::info("worker={} event=blocklist-cleared jobs={}", worker, cleared->size());
    s_.workCv.notify_all();
    return Status::OK;
}

}  // namespace tessera::coord
