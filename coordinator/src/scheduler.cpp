// The scheduler (scheduler.h): workers and their leases, which job and unit a worker gets
// next, unit sizing from measured render times, failed attempts and blocklists, and the
// extra passes of target-error jobs.
#include "scheduler.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "lifecycle.h"
#include "random_id.h"
#include "tessera/build_info.h"
#include "tessera/error.h"

namespace tessera::coord {

using grpc::Status;
using grpc::StatusCode;
using Lease = LeaseTable::Lease;

namespace {

HostFacts hostFactsOf(const v1::RegisterWorkerRequest& req) {
    HostFacts h;
    h.hostName = req.host_name();
    h.cpuModel = req.cpu_model();
    h.isa = req.isa();
    h.cores = std::max(0, req.cores());
    h.load = std::isfinite(req.load()) ? req.load() : -1;
    h.tags.assign(req.tags().begin(), req.tags().end());
    return h;
}

}  // namespace

Scheduler::Scheduler(FarmState& s, Fleet& fleet, JobLifecycle& life)
    : s_(s), fleet_(fleet), life_(life) {}

Status Scheduler::registerWorker(const v1::RegisterWorkerRequest& req, v1::RegisterWorkerReply* r) {
    for (auto [text, what] :
         {std::pair{&req.name(), "worker name"}, std::pair{&req.version(), "worker version"},
          std::pair{&req.host_name(), "host name"}, std::pair{&req.cpu_model(), "CPU model"},
          std::pair{&req.isa(), "worker ISA"}})
        if (std::string bad = checkText(*text, kMaxIdentifierBytes, what); !bad.empty())
            return Status(StatusCode::INVALID_ARGUMENT, bad);
    if (std::string bad = checkTags(req.tags(), "worker tag"); !bad.empty())
        return Status(StatusCode::INVALID_ARGUMENT, bad);
    WorkerRecord rec;
    rec.name = req.name();
    rec.threads = req.threads();
    rec.memoryBytes = req.memory_bytes();
    rec.version = req.version();
    // The id names the worker in every later call: a random part keeps other workers from
    // acting in its name.
    rec.id = fmt::format("w-{}-{}-{}", s_.instance, nextWorker_++, randomHex(8));
    if (rec.name.empty()) rec.name = rec.id;
    warnOfVersions(rec);
    fleet_.add(rec, hostFactsOf(req));
    // This run reads its own map, not the database: a fleet registering at once writes its
    // records side by side, none of them under a lock another call waits for.
    try {
        s_.store->saveWorker(rec);
    } catch (const std::exception& e) {
        s_.storage.failed("saving a worker", e.what());
    }
    spdlog::info("worker={} event=registered name={} threads={} version=\"{}\" host={} tags={}",
                 rec.id, rec.name, rec.threads, rec.version, req.host_name(),
                 fmt::join(req.tags(), ","));
    r->set_worker_id(rec.id);
    r->set_lease_ttl_ms(uint32_t(s_.opts.leaseTtl.count()));
    r->set_heartbeat_interval_ms(uint32_t(std::max<int64_t>(10, s_.opts.leaseTtl.count() / 3)));
    r->set_max_results_per_call(kMaxResultsPerCall);
    r->set_heartbeat_in_results(true);
    return Status::OK;
}

Status Scheduler::lease(const std::string& workerId, std::chrono::milliseconds wait,
                        v1::LeaseWorkReply* out, uint32_t maxUnits) {
    auto until = Clock::now() + std::min(wait, std::chrono::milliseconds(30000));
    std::unique_lock<std::mutex> lk(s_.mu);
    for (;;) {
        const int known = fleet_.change([&](WorkerRegistry& workers, const LeaseTable&) {
            const Worker* w = workers.find(workerId);
            if (!w || w->stopped) return w ? 1 : 0;
            workers.touch(workerId);
            return 2;
        });
        if (known == 0)
            return Status(StatusCode::NOT_FOUND,
                          fmt::format("unknown worker '{}': register again", workerId));
        if (known == 1)
            return Status(
                StatusCode::NOT_FOUND,
                fmt::format("worker '{}' has deregistered: register again to get work", workerId));
        // While results cannot be recorded, rendering more would only waste the workers:
        // they wait here until the state folder takes writes again.
        if (!s_.storage.failing() && grant(workerId, maxUnits, out) > 0) return Status::OK;
        const bool full = fleet_.leasesOf(workerId) >= boundOf(workerId);
        if (full) fleet_.waitForRoom(workerId, +1);
        // A worker waiting here is heard from: it is not late, however long the poll.
        fleet_.polling(workerId, +1);
        const bool over = s_.stopping || s_.workCv.wait_until(lk, until) == std::cv_status::timeout;
        fleet_.polling(workerId, -1);
        if (full) fleet_.waitForRoom(workerId, -1);
        if (over) {
            out->set_has_work(false);
            return Status::OK;
        }
    }
}

Status Scheduler::heartbeat(const std::string& workerId, const v1::HeartbeatRequest& req,
                            v1::HeartbeatReply* out) {
    constexpr int kMaxLeasesPerHeartbeat = int(kMaxLeasesPerWorker);
    if (req.lease_ids_size() > kMaxLeasesPerHeartbeat)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a heartbeat names at most {} leases, not {}",
                                  kMaxLeasesPerHeartbeat, req.lease_ids_size()));
    if (!fleet_.heartbeat(workerId, req, s_.opts.leaseTtl, out->mutable_revoked_lease_ids()))
        return Status(StatusCode::NOT_FOUND,
                      fmt::format("unknown worker '{}': register again", workerId));
    return Status::OK;
}

void Scheduler::expireLeases() {
    const auto now = Clock::now();
    const std::vector<Lease> expired =
        fleet_.endIf([&](const Lease& l) { return l.deadline <= now; });
    for (const Lease& l : expired) {
        if (Job* j = s_.jobs.find(l.jobId)) j->giveBackUnit(l.unit);
        spdlog::warn("job={} unit={} worker={} lease={} event=lease-expired requeued", l.jobId,
                     l.unit, l.workerId, l.id);
    }
    const bool any = !expired.empty();
    if (any) {
        fleet_.countExpired(expired.size());
        s_.workCv.notify_all();
    }
    // A worker that goes silent is offline only well after its leases expired.
    const std::vector<std::string> gone = fleet_.wentOffline();
    if (!gone.empty())
        reevaluateTakers(fmt::format("worker {} went offline", fleet_.nameOf(gone.front())));
    else if (any)
        reevaluateTakers("units of expired leases came back");
}

Status Scheduler::setPriority(const std::string& id, int priority, v1::JobInfo* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    if (farm::isTerminal(j->rec.state))
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: its priority no longer matters", id,
                                  farm::stateName(j->rec.state)));
    if (j->rec.spec.priority() != priority) {
        spdlog::info("job={} event=priority from={} to={}", id, j->rec.spec.priority(), priority);
        j->rec.spec.set_priority(priority);
        life_.persist(*j);
        // Idle long polls re-run assign with the new order.
        s_.workCv.notify_all();
    }
    j->describe(s_.storage.message(), out);
    return Status::OK;
}

bool Scheduler::assign(const std::string& workerId, std::string* leaseId, double* deadlineUnix,
                       v1::WorkUnit* wu) {
    if (!fleet_.takesWork(workerId)) return false;
    // Units the worker should leave to others are taken out while the next is looked for,
    // so that the best job is picked again without them, and then put back.
    std::vector<std::pair<Job*, uint32_t>> skipped;
    Job* best = nullptr;
    uint32_t u = 0;
    while (!best) {
        Job* j = s_.jobs.pickFor(workerId, s_.opts.blocklistAfter);
        if (!j) break;
        // A job whose tags the worker lacks is out of its sight the same way, all of it.
        const bool fits = fitsTags(*j, workerId);
        while (j->hasPendingUnit()) {
            const uint32_t next = j->takeUnit();
            if (fits && mayTake(*j, next, workerId)) {
                best = j;
                u = next;
                break;
            }
            skipped.emplace_back(j, next);
        }
    }
    for (auto [j, k] : skipped) j->giveBackUnit(k);
    if (!best) return false;
    Job& j = *best;
    ++j.served;
    if (j.rec.state == v1::JOB_STATE_QUEUED)
        life_.setState(j, v1::JOB_STATE_RUNNING, "first unit leased");

    Lease l;
    // Unguessable: whoever names a lease can complete or fail it.
    l.id = "l-" + randomHex(16);
    l.jobId = j.rec.id;
    l.workerId = workerId;
    l.unit = u;
    l.deadline = Clock::now() + s_.opts.leaseTtl;
    // A training unit returns statistics, not a tile: it has no tile contract.
    if (!GuideTraining::isTrainingUnit(u)) l.contract = j.contract(u);

    *leaseId = l.id;
    *deadlineUnix = farm::nowUnix() + double(s_.opts.leaseTtl.count()) / 1000.0;
    j.describeUnit(u, wu);
    spdlog::debug("job={} unit={} worker={} lease={} event=leased tile={} pass={}", j.rec.id, u,
                  workerId, l.id, wu->tile_index(), wu->pass());
    fleet_.addLease(std::move(l));
    return true;
}

uint32_t Scheduler::grant(const std::string& workerId, uint32_t n, v1::LeaseWorkReply* out) {
    const size_t held = fleet_.leasesOf(workerId);
    const uint32_t bound = boundOf(workerId);
    if (held >= bound) return 0;
    n = uint32_t(std::min<size_t>({std::max(n, 1u), kMaxUnitsPerCall, bound - held}));
    double deadline = 0;
    if (!assign(workerId, out->mutable_lease_id(), &deadline, out->mutable_unit())) {
        out->Clear();
        return 0;
    }
    out->set_has_work(true);
    out->set_deadline_unix(deadline);
    uint32_t given = 1;
    for (; given < n; ++given) {
        v1::LeasedUnit* more = out->add_more();
        if (!assign(workerId, more->mutable_lease_id(), &deadline, more->mutable_unit())) {
            out->mutable_more()->RemoveLast();
            break;
        }
        more->set_deadline_unix(deadline);
    }
    return given;
}

void Scheduler::release(const std::string& workerId,
                        const google::protobuf::RepeatedPtrField<std::string>& leaseIds) {
    bool any = false;
    for (const std::string& id : leaseIds) {
        Lease l;
        LeaseTable::Ended ended;
        // Only its own: a worker must not void another's work.
        if (!fleet_.find(id, &l, &ended) || l.id != id || l.workerId != workerId) continue;
        if (Job* j = s_.jobs.find(l.jobId); j && j->giveBackUnit(l.unit)) any = true;
        spdlog::info("job={} unit={} worker={} lease={} event=released requeued", l.jobId, l.unit,
                     workerId, id);
        fleet_.end(id, /*completed=*/false);
    }
    if (any) s_.workCv.notify_all();
}

void Scheduler::failUnit(Job& j, uint32_t u, const std::string& workerId, const std::string& msg) {
    const bool training = GuideTraining::isTrainingUnit(u);
    int attempts = 0;
    std::string what;
    const std::string name = fleet_.nameOf(workerId);
    if (training) {
        // A unit of an iteration that is over has nothing left to retry.
        attempts = j.training ? j.training->fail(u) : 0;
        if (attempts == 0) return;
        what = fmt::format("training unit {} (iteration {}, tile {})", u,
                           j.training->iterationOf(u), j.training->tileOf(u));
    } else {
        attempts = j.units.fail(u);
        // Users know workers by name (`tessera units`, the dashboard): the job's error names it
        // so.
        j.noteFailure(u, workerId, name, msg);
        try {
            s_.store->saveUnitAttempts(j.rec.id, u, attempts);
        } catch (const std::exception& e) {
            s_.storage.failed("saving unit attempts of " + j.rec.id, e.what());
        }
        const auto [tileIdx, pass] = j.units.id(u);
        what = fmt::format("unit {} (tile {}, pass {})", u, tileIdx, pass);
    }
    ++j.rec.failedAttempts;
    int wf = ++j.rec.workerFailures[workerId];
    fleet_.noteFailed(workerId);
    const std::string who = name.empty() ? workerId : name;
    spdlog::warn("job={} unit={} worker={} event=unit-failed attempt={} error={}", j.rec.id, u,
                 workerId, attempts, msg);
    if (wf == s_.opts.blocklistAfter)
        spdlog::warn("job={} worker={} event=blocklisted failures={}", j.rec.id, workerId, wf);
    if (attempts >= s_.opts.maxAttempts) {
        life_.fail(j, fmt::format("{} failed {} times; last error from worker {}: {}", what,
                                  attempts, who, msg));
    } else if (wf >= s_.opts.blocklistAfter && !anyWorkerMayTake(j)) {
        // Its failures may be spread over several units (threads of one worker failing at
        // once), so that no unit reaches its own limit: without this the job would wait for
        // a worker that is not there.
        life_.fail(j, fmt::format("every online worker is blocklisted from the job (each failed {} "
                                  "times); last error from worker {} on {}: {}",
                                  s_.opts.blocklistAfter, who, what, msg));
    } else {
        if (training)
            j.training->queue(u);
        else
            j.units.queue(u, j.units[u].key);
        life_.persist(j);
        s_.workCv.notify_all();
    }
}

bool Scheduler::fitsTags(const Job& j, const std::string& workerId) const {
    if (j.rec.spec.require_tags().empty()) return true;
    return fleet_.read([&](const WorkerRegistry& workers, const LeaseTable&) {
        const Worker* w = workers.find(workerId);
        return w && hasTags(w->host.tags, j.rec.spec.require_tags());
    });
}

void Scheduler::warnOfVersions(const WorkerRecord& joining) const {
    std::string other;
    if (joining.version != fullVersion()) other = fullVersion() + " (the coordinator's)";
    if (other.empty())
        fleet_.read([&](const WorkerRegistry& workers, const LeaseTable&) {
            for (const auto& [id, w] : workers.all())
                if (other.empty() && workers.online(w) && w.rec.version != joining.version)
                    other = fmt::format("{} (worker {})", w.rec.version, w.rec.name);
        });
    if (!other.empty())
        spdlog::warn("worker={} event=version-mismatch name={} version=\"{}\" other=\"{}\"",
                     joining.id, joining.name, joining.version, other);
}

uint32_t Scheduler::boundOf(const std::string& workerId) {
    return fleet_.change([&](WorkerRegistry& workers, const LeaseTable&) {
        return leaseBound(workers.threadsOf(workerId),
                          workers.mergedWithin(workerId, s_.opts.leaseTtl));
    });
}

bool Scheduler::blocklisted(const Job& j, const std::string& workerId) const {
    auto f = j.rec.workerFailures.find(workerId);
    return f != j.rec.workerFailures.end() && f->second >= s_.opts.blocklistAfter;
}

bool Scheduler::anyWorkerMayTake(const Job& j) const {
    return fleet_.read([&](const WorkerRegistry& workers, const LeaseTable&) {
        for (const auto& [id, w] : workers.all())
            if (workers.online(w) && workers.takesWork(id) && !blocklisted(j, id) &&
                hasTags(w.host.tags, j.rec.spec.require_tags()))
                return true;
        return false;
    });
}

bool Scheduler::mayTake(const Job& j, uint32_t u, const std::string& workerId) const {
    auto f = j.failures.find(u);
    if (f == j.failures.end()) return true;
    auto failedOn = [&](const std::string& id) {
        return std::any_of(f->second.begin(), f->second.end(),
                           [&](const v1::UnitAttempt& a) { return a.worker_id() == id; });
    };
    if (!failedOn(workerId)) return true;
    return fleet_.read([&](const WorkerRegistry& workers, const LeaseTable&) {
        for (const auto& [id, w] : workers.all())
            if (id != workerId && workers.online(w) && workers.takesWork(id) &&
                !blocklisted(j, id) && !failedOn(id) &&
                hasTags(w.host.tags, j.rec.spec.require_tags()))
                return false;
        return true;
    });
}

bool Scheduler::noTaker(const Job& j) const {
    if (farm::isTerminal(j.rec.state) || !j.hasPendingUnit()) return false;
    if (std::none_of(j.rec.workerFailures.begin(), j.rec.workerFailures.end(),
                     [&](const auto& f) { return f.second >= s_.opts.blocklistAfter; }))
        return false;
    return fleet_.read([&](const WorkerRegistry& workers, const LeaseTable&) {
        bool excluded = false;
        for (const auto& [id, w] : workers.all()) {
            // A worker without the job's tags could never take it: it counts for nothing.
            if (!workers.online(w) || !hasTags(w.host.tags, j.rec.spec.require_tags())) continue;
            const bool blocked = blocklisted(j, id);
            if (!blocked && workers.takesWork(id)) return false;
            excluded |= blocked;
        }
        return excluded;
    });
}

bool Scheduler::failIfNoTaker(Job& j, const std::string& why) {
    if (!noTaker(j)) return false;
    // The latest failure says what the blocklisted workers ran into.
    std::string last;
    const v1::UnitAttempt* latest = nullptr;
    uint32_t unit = 0;
    for (const auto& [u, attempts] : j.failures)
        for (const v1::UnitAttempt& a : attempts)
            if (!latest || a.time_unix() >= latest->time_unix()) {
                latest = &a;
                unit = u;
            }
    if (latest) {
        const auto [tileIdx, pass] = j.units.id(unit);
        last = fmt::format("; last error from worker {} on unit {} (tile {}, pass {}): {}",
                           latest->worker().empty() ? latest->worker_id() : latest->worker(), unit,
                           tileIdx, pass, latest->error());
    }
    spdlog::warn("job={} event=no-worker-may-take reason=\"{}\"", j.rec.id, why);
    life_.fail(j, fmt::format("every online worker that takes work is blocklisted from the job "
                              "(each failed {} times){}{}",
                              s_.opts.blocklistAfter, why.empty() ? "" : " since " + why, last));
    return true;
}

void Scheduler::reevaluateTakers(const std::string& why) {
    for (auto& [id, jp] : s_.jobs.all()) failIfNoTaker(*jp, why);
}

void Scheduler::noteUnitTime(const Job& j, uint32_t unit, double seconds) {
    const double samples =
        double(j.units.tileOf(unit).area()) * double(j.units.passOf(unit).count());
    s_.unitRates.note(unitRateKey(j.rec.spec), samples, seconds);
}

void Scheduler::refine(Job& j, uint32_t tile) {
    // Only this tile's own pixels changed much; its neighbours' estimates move a little with
    // its border splats and are refreshed at their own next merge.
    const Rect& r = j.units.tiles()[tile];
    const ErrorEstimator::RegionEstimate e = j.merged.regionEstimate(r);
    j.units.setTileError(tile, e.relMSE, e.reliability() == ErrorEstimator::Reliability::Reliable);
    scheduleRefinement(j);
}

void Scheduler::scheduleRefinement(Job& j) {
    const Refinement plan = j.units.refine(j.rec.spec.target_error());
    if (!plan.ready) return;
    j.errorEstimate = plan.imageError;
    // The whole image's, as a local render's (the tiles' own flags decide their passes).
    j.imageEstimate();
    j.estimateReliability = j.imageReliability();
    // Passes for workers that may not take them would wait for ever.
    if (!plan.more.empty() && failIfNoTaker(j, "its tiles got more passes")) return;
    s_.workCv.notify_all();
}

uint32_t Scheduler::requeueLeasesOf(const std::string& workerId, const char* reason) {
    uint32_t requeued = 0;
    if (fleet_.leasesOf(workerId) == 0) return 0;
    for (const Lease& l : fleet_.endIf([&](const Lease& l) { return l.workerId == workerId; })) {
        if (Job* j = s_.jobs.find(l.jobId); j && j->giveBackUnit(l.unit)) ++requeued;
        spdlog::info("job={} unit={} worker={} lease={} event=revoked reason={}", l.jobId, l.unit,
                     l.workerId, l.id, reason);
    }
    if (requeued) s_.workCv.notify_all();
    return requeued;
}

Status Scheduler::deregisterWorker(const std::string& workerId) {
    std::string name;
    const bool known = fleet_.change([&](WorkerRegistry& workers, const LeaseTable&) {
        Worker* w = workers.find(workerId);
        if (!w) return false;
        w->stopped = true;
        w->lastSeenUnix = farm::nowUnix();
        name = w->rec.name;
        return true;
    });
    if (!known) return Status(StatusCode::NOT_FOUND, fmt::format("unknown worker '{}'", workerId));
    const uint32_t requeued = requeueLeasesOf(workerId, "deregistered");
    spdlog::info("worker={} event=deregistered name={} requeued={}", workerId, name, requeued);
    reevaluateTakers(fmt::format("worker {} deregistered", name));
    return Status::OK;
}

}  // namespace tessera::coord
