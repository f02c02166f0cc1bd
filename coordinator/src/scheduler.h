// The scheduler: workers and their leases (kept in the Fleet, fleet.h), which job and unit
// a worker gets next (by the decisions of scheduling.h), failed attempts and blocklists,
// unit sizing from measured render times, and the extra passes of target-error jobs.
#pragma once

#include <google/protobuf/repeated_ptr_field.h>
#include <grpcpp/support/status.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

#include "farm_state.h"
#include "fleet.h"
#include "job.h"
#include "scheduling.h"
#include "tessera/v1/client.pb.h"
#include "tessera/v1/worker.pb.h"

namespace tessera::coord {

class JobLifecycle;

class Scheduler {
public:
    Scheduler(FarmState& s, Fleet& fleet, JobLifecycle& life);
    Scheduler(const Scheduler&) = delete;
    Scheduler& operator=(const Scheduler&) = delete;

    // Without the farm's lock: these need only the fleet's.
    grpc::Status registerWorker(const v1::RegisterWorkerRequest& req, v1::RegisterWorkerReply* out);
    // `workerId`'s heartbeat: a Heartbeat call's (its own worker_id), or the one a
    // CompleteWork carries (the call's worker_id).
    grpc::Status heartbeat(const std::string& workerId, const v1::HeartbeatRequest& req,
                           v1::HeartbeatReply* out);
    // Takes the farm's lock itself. Waits up to `wait` for work, then hands out up to
    // `maxUnits` units (0 or 1: one). A worker at its lease bound waits for room: one of its
    // leases ending. A deregistered worker is refused (NOT_FOUND) until it registers again.
    grpc::Status lease(const std::string& workerId, std::chrono::milliseconds wait,
                       v1::LeaseWorkReply* out, uint32_t maxUnits);

    // The others are called with the farm's lock (s.mu) held.
    // A stopping worker: shown as stopped at once, the units it still holds are requeued, and
    // it gets no more until it registers again.
    grpc::Status deregisterWorker(const std::string& workerId);
    // Pending units of the job are scheduled by the new priority from the next lease on.
    grpc::Status setPriority(const std::string& id, int priority, v1::JobInfo* out);
    // Ends the leases whose deadline passed; their units go back to the queue. Then, if units
    // came back or workers went offline, fails the jobs no online worker may take any more.
    void expireLeases();
    // Fails every job that no online worker may take any more (see noTaker), saying `why` it
    // became so (a worker left, went offline or stopped taking work).
    void reevaluateTakers(const std::string& why);

    // Up to `n` units (at least one) in one reply, each a lease of its own, within the
    // worker's lease bound (leaseBound); returns how many.
    uint32_t grant(const std::string& workerId, uint32_t n, v1::LeaseWorkReply* out);
    // Ends the listed leases that `workerId` holds and requeues their units (no attempt).
    void release(const std::string& workerId,
                 const google::protobuf::RepeatedPtrField<std::string>& leaseIds);
    // Ends the worker's leases, their units back in the queue; returns how many.
    uint32_t requeueLeasesOf(const std::string& workerId, const char* reason);
    // A failed attempt: the unit goes back to the queue, or the job fails when the unit
    // reached its attempts or no online worker that takes work may take the job any more.
    void failUnit(Job& j, uint32_t unit, const std::string& workerId, const std::string& msg);
    // A merged unit's render time, for sizing later jobs of the scene.
    void noteUnitTime(const Job& j, uint32_t unit, double seconds);
    // Target-error jobs: after a merge of `tile`, gives passes to the tiles above their target.
    void refine(Job& j, uint32_t tile);
    void scheduleRefinement(Job& j);

private:
    // One unit for the worker, by priority and fairness; false: none it may take.
    bool assign(const std::string& workerId, std::string* leaseId, double* deadlineUnix,
                v1::WorkUnit* unit);
    // Whether the worker has every tag the job requires.
    bool fitsTags(const Job& j, const std::string& workerId) const;
    // Logs a warning when a registering worker runs another version than the coordinator
    // or an online worker.
    void warnOfVersions(const WorkerRecord& joining) const;
    // Leases the worker may hold now (leaseBound of its threads and recent merges).
    uint32_t boundOf(const std::string& workerId);
    bool blocklisted(const Job& j, const std::string& workerId) const;
    // Whether some online worker that takes work is not blocklisted from the job.
    bool anyWorkerMayTake(const Job& j) const;
    // A retry goes elsewhere first: false if unit `u` failed on the worker while another
    // online worker that takes work, is not blocklisted from the job and has not failed the
    // unit either may still take it.
    bool mayTake(const Job& j, uint32_t u, const std::string& workerId) const;
    // Whether the job waits for a worker that is not there: it has units waiting, an online
    // worker is blocklisted from it and none online that takes work may take it. No worker
    // online at all is no reason: one may come.
    bool noTaker(const Job& j) const;
    // Fails the job with the reason if noTaker; true if it did.
    bool failIfNoTaker(Job& j, const std::string& why);

    FarmState& s_;
    Fleet& fleet_;
    JobLifecycle& life_;
    std::atomic<uint64_t> nextWorker_{1};
};

}  // namespace tessera::coord
