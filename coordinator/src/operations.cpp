// Job and worker control for operators (the CLI's priority/retry/delete/units/worker
// commands and the dashboard's buttons): retrying and deleting jobs, the unit list with its
// attempts, worker modes (drain, disable), blocklists and deregistration.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "coordinator.h"
#include "tessera/error.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

namespace {

Status noJob(const std::string& id) { return unknownJob(id); }

}  // namespace

uint32_t Coordinator::requeueLeasesOf(const std::string& workerId, const char* reason) {
    uint32_t requeued = 0;
    if (leases_.countOf(workerId) == 0) return 0;
    leases_.endIf([&](const Lease& l) { return l.workerId == workerId; },
                  [&](const Lease& l) {
                      if (Job* j = jobs_.find(l.jobId); j && j->units.giveBack(l.unit)) ++requeued;
                      spdlog::info("job={} unit={} worker={} lease={} event=revoked reason={}",
                                   l.jobId, l.unit, l.workerId, l.id, reason);
                  });
    if (requeued) workCv_.notify_all();
    return requeued;
}

std::map<std::string, Coordinator::WorkerUse> Coordinator::workerUse() const {
    std::map<std::string, WorkerUse> use;
    for (const auto& [lid, l] : leases_.active()) {
        WorkerUse& u = use[l.workerId];
        ++u.leases;
        u.jobs.insert(l.jobId);
    }
    for (auto& [worker, jobs] : jobs_.blocklists(opts_.blocklistAfter))
        use[worker].blocklisted.insert(jobs.begin(), jobs.end());
    return use;
}

void Coordinator::fillWorker(const std::string& id, const Worker& w, v1::WorkerInfo* i) const {
    WorkerUse use;
    if (leases_.countOf(id) > 0)
        for (const auto& [lid, l] : leases_.active())
            if (l.workerId == id) {
                ++use.leases;
                use.jobs.insert(l.jobId);
            }
    for (const auto& [jid, j] : jobs_.all())
        if (auto f = j->rec.workerFailures.find(id);
            f != j->rec.workerFailures.end() && f->second >= opts_.blocklistAfter)
            use.blocklisted.insert(jid);
    fillWorker(id, w, use, i);
}

void Coordinator::fillWorker(const std::string& id, const Worker& w, const WorkerUse& use,
                             v1::WorkerInfo* i) const {
    i->set_worker_id(id);
    i->set_name(w.rec.name);
    i->set_threads(w.rec.threads);
    i->set_memory_bytes(w.rec.memoryBytes);
    i->set_version(w.rec.version);
    i->set_online(workers_.online(w));
    i->set_stopped(w.stopped);
    i->set_leases(use.leases);
    for (const auto& j : use.jobs) i->add_job_ids(j);
    for (const auto& j : use.blocklisted) i->add_blocklisted_job_ids(j);
    i->set_units_done(w.done);
    i->set_units_failed(w.failed);
    i->set_last_seen_unix(w.lastSeenUnix);
    i->set_mode(workers_.modeOf(w.rec.name));
}

Status Coordinator::retry(const std::string& id, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* jp = jobs_.find(id);
    if (!jp) return noJob(id);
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
    if (const uint64_t reserved = jobs_.memoryReserved();
        reserved + j.memoryBytes > opts_.limits.maxMemory)
        return Status(
            StatusCode::RESOURCE_EXHAUSTED,
            fmt::format("the job needs {:.2f} GiB of merge buffers and the queued and "
                        "running jobs hold {:.2f} GiB of the {:.2f} GiB all jobs may use "
                        "(--max-memory): wait for a job to finish",
                        double(j.memoryBytes) / double(1 << 30), double(reserved) / double(1 << 30),
                        double(opts_.limits.maxMemory) / double(1 << 30)));
    if (storage_.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot write its state folder: {}", storage_.message()));
    try {
        j.journal = std::make_shared<Journal>(jobDir(j.rec.id), opts_.fsync);
        if (opts_.syncFunction) j.journal->setSyncFunctionForTesting(opts_.syncFunction);
    } catch (const std::exception& e) {
        storage_.failed("creating a job's journal", e.what());
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot write its state folder: {}", e.what()));
    }
    // An ended job keeps no merge buffers (only its partial image): it starts over, and its
    // units get their attempts back.
    const std::vector<uint32_t> attempted = j.units.attempted();
    j.units.restart();
    j.errorEstimate = -1;
    j.estimatedAtDone = ~0u;
    j.renderSeconds = 0;
    j.renderEnded = false;
    j.failures.clear();
    j.unitWorkers.clear();
    for (uint32_t u : attempted) {
        try {
            store_->saveUnitAttempts(j.rec.id, u, 0);
        } catch (const std::exception& e) {
            storage_.failed("saving unit attempts of " + j.rec.id, e.what());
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
        fs::remove(logPath(j.rec.id), ec);
    }
    j.cpuSeconds = 0;
    reloadReference(j);
    openLog(j);
    j.rec.error.clear();
    j.rec.resultExr.clear();
    j.rec.resultPng.clear();
    j.rec.startedUnix = j.rec.finishedUnix = 0;
    j.rec.invalidSamples = j.rec.samplesTotal = 0;
    j.mergedSinceCheckpoint = 0;
    j.lastCheckpoint = Clock::now();
    j.finishPending = false;
    spdlog::info("job={} event=retried units={}", id, j.units.pendingCount());
    setState(j, v1::JOB_STATE_QUEUED, "retried by the client: it starts over");
    workCv_.notify_all();
    j.describe(storage_.message(), out);
    return Status::OK;
}

Status Coordinator::remove(const std::string& id, v1::JobState* before) {
    std::unique_lock<std::mutex> lk(mu_);
    Job* j = jobs_.find(id);
    if (!j) return noJob(id);
    *before = j->rec.state;
    if (!farm::isTerminal(j->rec.state)) {
        revokeLeasesOf(*j);
        setState(*j, v1::JOB_STATE_CANCELLED, "cancelled to be deleted");
    }
    // A merge being synced or a checkpoint being written holds the job without the lock:
    // both end within an fsync.
    for (;;) {
        j = jobs_.find(id);
        if (!j) return noJob(id);  // deleted by a concurrent call
        if (j->inflight.empty() && !j->checkpointing && !j->writingResult) break;
        lk.unlock();
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        lk.lock();
    }
    std::vector<fs::path> files{jobDir(id)};
    if (!j->rec.resultExr.empty()) files.emplace_back(j->rec.resultExr);
    if (!j->rec.resultPng.empty()) files.emplace_back(j->rec.resultPng);
    files.push_back(logPath(id));
    try {
        store_->deleteJob(id);
    } catch (const Error& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    jobs_.erase(id);
    spdlog::info("job={} event=deleted was={}", id, farm::stateName(*before));
    // Watchers wake up and find the job gone.
    eventCv_.notify_all();
    lk.unlock();
    for (const auto& f : files) {
        std::error_code ec;
        fs::remove_all(f, ec);
    }
    return Status::OK;
}

Status Coordinator::units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* jp = jobs_.find(req.job_id());
    if (!jp) return noJob(req.job_id());
    const Job& j = *jp;
    std::map<uint32_t, const Lease*> leased;
    for (const auto& [lid, l] : leases_.active())
        if (l.jobId == j.rec.id) leased[l.unit] = &l;
    uint32_t matched = 0;
    for (uint32_t u = 0; u < j.units.size(); ++u) {
        const Unit& unit = j.units[u];
        if (req.failed_only() && unit.attempts == 0 && !j.failures.count(u)) continue;
        if (matched++ < req.offset()) continue;
        if (req.limit() && uint32_t(out->units_size()) >= req.limit()) continue;
        v1::UnitInfo* i = out->add_units();
        const auto [tile, pass] = j.units.id(u);
        i->set_unit(u);
        i->set_tile(tile);
        i->set_pass(pass);
        const Rect& r = j.units.tiles()[tile];
        farm::toProto(r, i->mutable_rect());
        i->set_sample_begin(j.units.passes()[pass].begin);
        i->set_sample_end(j.units.passes()[pass].end);
        v1::UnitState st = v1::UNIT_STATE_PENDING;
        switch (unit.state) {
            case UnitState::Pending:
                st = j.units.scheduled(u) ? v1::UNIT_STATE_PENDING : v1::UNIT_STATE_UNSCHEDULED;
                break;
            case UnitState::Leased: st = v1::UNIT_STATE_LEASED; break;
            case UnitState::Merging: st = v1::UNIT_STATE_MERGING; break;
            case UnitState::Done: st = v1::UNIT_STATE_DONE; break;
        }
        // A finished job's units are all done, also after a restart that kept only its record.
        if (j.rec.state == v1::JOB_STATE_DONE && st != v1::UNIT_STATE_UNSCHEDULED &&
            !j.units.adaptive())
            st = v1::UNIT_STATE_DONE;
        i->set_state(st);
        i->set_attempts(uint32_t(unit.attempts));
        if (auto f = j.failures.find(u); f != j.failures.end())
            for (const auto& a : f->second) *i->add_failures() = a;
        if (auto l = leased.find(u); l != leased.end()) {
            i->set_worker(workers_.nameOf(l->second->workerId));
        } else if (unit.by > 0 && unit.by <= j.unitWorkers.size()) {
            i->set_worker(j.unitWorkers[unit.by - 1]);
        }
        i->set_render_seconds(unit.seconds);
    }
    out->set_total(matched);
    return Status::OK;
}

Status Coordinator::setWorkerMode(const std::string& worker, v1::WorkerMode mode,
                                  std::vector<v1::WorkerInfo>* out) {
    std::lock_guard<std::mutex> g(mu_);
    std::vector<std::string> ids = workers_.match(worker);
    if (ids.empty())
        return Status(StatusCode::NOT_FOUND, fmt::format("no worker with id or name '{}'", worker));
    const std::string name = workers_.nameOf(ids.front());
    workers_.setMode(name, mode);
    // Every worker of that name follows, whichever was named.
    ids = workers_.match(name);
    if (mode == v1::WORKER_MODE_DISABLED)
        for (const auto& id : ids) requeueLeasesOf(id, "disabled");
    spdlog::info("worker={} event=mode mode={}", name, v1::WorkerMode_Name(mode));
    for (const auto& id : ids) fillWorker(id, *workers_.find(id), &out->emplace_back());
    workCv_.notify_all();
    return Status::OK;
}

Status Coordinator::clearBlocklist(const std::string& worker, const std::string& jobId,
                                   std::vector<std::string>* cleared) {
    std::lock_guard<std::mutex> g(mu_);
    std::vector<std::string> ids = workers_.match(worker);
    if (ids.empty())
        return Status(StatusCode::NOT_FOUND, fmt::format("no worker with id or name '{}'", worker));
    if (!jobId.empty() && !jobs_.find(jobId)) return noJob(jobId);
    for (auto& [jid, jp] : jobs_.all()) {
        if (!jobId.empty() && jid != jobId) continue;
        bool any = false, was = false;
        for (const auto& id : ids) {
            auto f = jp->rec.workerFailures.find(id);
            if (f == jp->rec.workerFailures.end()) continue;
            was |= f->second >= opts_.blocklistAfter;
            jp->rec.workerFailures.erase(f);
            any = true;
        }
        if (was) cleared->push_back(jid);
        if (any) persist(*jp);
    }
    spdlog::info("worker={} event=blocklist-cleared jobs={}", worker, cleared->size());
    workCv_.notify_all();
    return Status::OK;
}

Status Coordinator::deregisterWorker(const std::string& workerId) {
    std::lock_guard<std::mutex> g(mu_);
    Worker* w = workers_.find(workerId);
    if (!w) return Status(StatusCode::NOT_FOUND, fmt::format("unknown worker '{}'", workerId));
    w->stopped = true;
    w->lastSeenUnix = farm::nowUnix();
    const uint32_t requeued = requeueLeasesOf(workerId, "deregistered");
    spdlog::info("worker={} event=deregistered name={} requeued={}", workerId, w->rec.name,
                 requeued);
    return Status::OK;
}

}  // namespace tessera::coord
