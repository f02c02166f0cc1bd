// The coordinator: jobs cut into units (tile x pass), handed to workers on leases, their
// results merged exactly once into each job's buffer, all of it durable across restarts.
// A thin facade over the manager of each concern, each a class of its own. The workers and
// their leases are the Fleet's (fleet.h) and the jobs' events JobEvents' (job_events.h),
// each under a lock of its own; the rest of the farm's
// state (farm_state.h) is under the farm's lock, which the facade takes for most calls and
// the worker side's managers take themselves:
//   JobLifecycle (lifecycle.h)   admission, state changes, records, partial and final images
//   Scheduler (scheduler.h)      workers, leases, which unit goes where, failures, sizing
//   Merger (merger.h)            results checked, decoded, journaled and merged
//   Durability (durability.h)    checkpoints and recovery
//   Views (views.h)              what clients and the dashboard read
//   Operations (operations.h)    operators' job and worker controls
//   JobLogs (job_log_ops.h)      convergence logs
//   StateFolder (state_folder.h) retention, blob collection, the blob index
// Their state lives in classes tested on their own: a job's units (unit_book), the job
// (job), the job table, the fleet (fleet: the workers, worker_registry, and the leases,
// lease_table), the unit rates (unit_rates), the jobs' events (job_events, event_log).
#pragma once

#include <grpcpp/support/status.h>

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "durability.h"
#include "farm_state.h"
#include "job_log_ops.h"
#include "lifecycle.h"
#include "merger.h"
#include "operations.h"
#include "scheduler.h"
#include "state_folder.h"
#include "tessera/v1/client.pb.h"
#include "tessera/v1/worker.pb.h"
#include "views.h"

namespace tessera::coord {

class Coordinator {
public:
    using Clock = coord::Clock;

    // Resumes every job the store knows that had not finished (see docs/farm.md, "State").
    Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store);
    ~Coordinator();
    void shutdown();  // wakes every waiter; long polls return empty
    // Checkpoints every running job now (SIGTERM: nothing to replay at the next start).
    void flush();
    // The blob index in the store (called once a blob is on disk).
    void blobStored(const Digest& d);

    farm::BlobDir& blobs() { return s_.blobs; }
    // Whether workers may fetch blob `d`: not if it is a job's reference (which only the
    // coordinator reads) and no job's scene file.
    bool workersMayFetch(const Digest& d);
    // A guide a running path_guided job trains or renders with (guide_training.h), which
    // workers fetch like any blob; null: none of that digest.
    std::shared_ptr<const std::string> guideBlob(const Digest& d);
    const CoordinatorOptions& options() const { return s_.opts; }
    // A client was told the blob is here: garbage collection spares it for a while.
    void holdBlob(const Digest& d);
    // Removes the ended jobs beyond retention (also run every half second and at start).
    void applyRetention();

    // Client side.
    // `client` identifies the submitter for the per-client job limit.
    grpc::Status submit(const v1::JobSpec& spec, std::string* jobId,
                        const std::string& client = "local");
    grpc::Status getJob(const std::string& id, v1::JobInfo* out);
    // A page of jobs in submission order after the one `pageToken` names (empty: from the
    // first); *next is the token of the following page, empty after the last.
    std::vector<v1::JobInfo> listJobs(uint32_t pageSize = 0, const std::string& pageToken = "",
                                      std::string* next = nullptr);
    static constexpr uint32_t kMaxPageSize = Views::kMaxPageSize;
    grpc::Status cancel(const std::string& id, v1::JobState* state);
    // Events with sequence > `after`; blocks until there is one, the job ends, `until`
    // passes or `stop()` says so. Sets *ended when the job's last event has been returned.
    grpc::Status waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                            std::vector<v1::WatchJobReply>* out, bool* ended);
    // The final image's file, or a partial one encoded now.
    grpc::Status result(const std::string& id, bool partial, v1::ResultFormat fmt,
                        std::string* bytes, uint64_t* sppReached, bool* final);
    std::vector<v1::WorkerInfo> listWorkers();

    // Worker side.
    grpc::Status registerWorker(const v1::RegisterWorkerRequest& req, v1::RegisterWorkerReply* out);
    // Waits up to `wait` for work, then hands out up to `maxUnits` units (0 or 1: one).
    grpc::Status lease(const std::string& workerId, std::chrono::milliseconds wait,
                       v1::LeaseWorkReply* out, uint32_t maxUnits = 1);
    grpc::Status heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatReply* out);
    // Merges or records the result; with want_units, the reply also carries the next units.
    grpc::Status complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out);
    static constexpr uint32_t kMaxUnitsPerCall = coord::kMaxUnitsPerCall;
    static constexpr uint32_t kMaxLeasesPerWorker = coord::kMaxLeasesPerWorker;
    static constexpr uint32_t kMaxResultsPerCall = coord::kMaxResultsPerCall;

    // Expires leases whose deadline passed (also run by a background thread).
    void expireLeases();

    // ---- Dashboard and metrics ----
    // Re-prioritises a queued or running job; its pending units are scheduled by the new
    // priority from the next lease on. Terminal jobs refuse (FAILED_PRECONDITION).
    grpc::Status setPriority(const std::string& id, int priority, v1::JobInfo* out);
    // The current image as an 8-bit sRGB PNG, `exposure` stops applied: the final image
    // once done, else the accumulation buffer as it stands.
    grpc::Status preview(const std::string& id, float exposure, std::string* png,
                         uint64_t* sppReached);
    using TileStat = coord::TileStat;
    grpc::Status tileStats(const std::string& id, std::vector<TileStat>* out);
    using ConvergencePoint = JobLogs::ConvergencePoint;
    // The rows of the job's convergence log that have an error, in time order.
    grpc::Status convergence(const std::string& id, std::vector<ConvergencePoint>* out);
    // The job's convergence log as CSV (results/JOB.convergence.csv).
    grpc::Status convergenceLog(const std::string& id, std::string* csv);
    // Worker id -> ids of the jobs it is blocklisted from.
    std::map<std::string, std::vector<std::string>> blocklists();
    using Metrics = Views::Metrics;
    Metrics metrics();

    // ---- Job, unit and worker control ----
    // A failed or cancelled job back to queued; refused for others (FAILED_PRECONDITION).
    grpc::Status retry(const std::string& id, v1::JobInfo* out);
    // A queued or running job leases no more units (those out are merged) until resumed.
    grpc::Status pause(const std::string& id, v1::JobInfo* out);
    grpc::Status resume(const std::string& id, v1::JobInfo* out);
    // A queued, running, paused or done job raised to `spp` in total and, a target-error
    // job, to a lower `targetError` (0: either unchanged); see Operations::extend.
    grpc::Status extend(const std::string& id, uint64_t spp, double targetError, v1::JobInfo* out);
    // Cancels the job if it is queued or running, then forgets it and removes its files;
    // *before receives the state it had.
    grpc::Status remove(const std::string& id, v1::JobState* before);
    grpc::Status units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out);
    // What the workers logged while rendering the unit, an entry per attempt (unit_logs.h;
    // defined in services_unit_log.cpp).
    grpc::Status unitLog(const std::string& id, uint32_t unit, v1::GetUnitLogReply* out);
    // `worker` is an id or a name; a mode is kept per name, so that a worker that registers
    // again under the same name keeps it (for this coordinator run).
    grpc::Status setWorkerMode(const std::string& worker, v1::WorkerMode mode,
                               std::vector<v1::WorkerInfo>* out);
    // Forgets the worker's failures on `jobId` (empty: on every job); *cleared receives the
    // jobs that had blocklisted it.
    grpc::Status clearBlocklist(const std::string& worker, const std::string& jobId,
                                std::vector<std::string>* cleared);
    // A stopping worker: shown as stopped at once, the units it still holds are requeued.
    grpc::Status deregisterWorker(const std::string& workerId);

private:
    // Waits while the job's partial image is being written.
    void awaitPartial(const std::string& id);

    FarmState s_;
    Fleet fleet_;
    JobEvents events_;
    JobLogs logs_{s_};
    JobLifecycle life_{s_, fleet_, events_, logs_};
    Scheduler sched_{s_, fleet_, life_};
    Merger merger_{s_, fleet_, life_, logs_, sched_};
    Durability durability_{s_, life_, logs_, sched_};
    Views views_{s_, fleet_, events_};
    Operations ops_{s_, fleet_, events_, life_, logs_, sched_, views_};
    StateFolder folder_{s_, fleet_, events_};
    std::thread reaper_, checkpointer_;
};

}  // namespace tessera::coord
