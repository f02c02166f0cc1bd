// Job and worker control for operators (the CLI's retry/delete/worker commands and the
// dashboard's buttons): retrying and deleting jobs, worker modes (drain, disable) and
// blocklists.
#pragma once

#include <grpcpp/support/status.h>

#include <mutex>
#include <string>
#include <vector>

#include "farm_state.h"
#include "fleet.h"
#include "job_events.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class JobLifecycle;
class JobLogs;
class Scheduler;
class Views;

class Operations {
public:
    Operations(FarmState& s, Fleet& fleet, JobEvents& events, JobLifecycle& life, JobLogs& logs,
               Scheduler& sched, Views& views)
        : s_(s),
          fleet_(fleet),
          events_(events),
          life_(life),
          logs_(logs),
          sched_(sched),
          views_(views) {}

    // Every function is called with s.mu held; remove releases it while it waits for the
    // job's merges and checkpoint and while it deletes the files.

    // A failed or cancelled job back to queued; refused for others (FAILED_PRECONDITION).
    grpc::Status retry(const std::string& id, v1::JobInfo* out);
    // A queued or running job paused: it leases no more units (those out are merged);
    // resume takes a paused one back to where it was (queued or running). Either on a job
    // already so answers with it as it is; an ended job refuses (FAILED_PRECONDITION).
    grpc::Status pause(const std::string& id, v1::JobInfo* out);
    grpc::Status resume(const std::string& id, v1::JobInfo* out);
    // Raises a queued, running, paused or done job to `spp` in total (0: unchanged) and a
    // target-error job's target to `targetError` (0: unchanged): its passes stay, new ones of
    // the same size follow, and a done job continues from the merge state it kept. A failed
    // or cancelled job refuses (retry it first). Releases the lock while a done job's state
    // is read.
    grpc::Status extend(std::unique_lock<std::mutex>& lk, const std::string& id, uint64_t spp,
                        double targetError, v1::JobInfo* out);
    // Cancels the job if it is queued or running, then forgets it and removes its files;
    // *before receives the state it had.
    grpc::Status remove(std::unique_lock<std::mutex>& lk, const std::string& id,
                        v1::JobState* before);
    // `worker` is an id or a name; a mode is kept per name, so that a worker that registers
    // again under the same name keeps it (for this coordinator run).
    grpc::Status setWorkerMode(const std::string& worker, v1::WorkerMode mode,
                               std::vector<v1::WorkerInfo>* out);
    // Forgets the worker's failures on `jobId` (empty: on every job); *cleared receives the
    // jobs that had blocklisted it.
    grpc::Status clearBlocklist(const std::string& worker, const std::string& jobId,
                                std::vector<std::string>* cleared);

private:
    // The spec an extension gives the job, or why it cannot have it.
    grpc::Status extendedSpec(const Job& j, uint64_t spp, double targetError,
                              v1::JobSpec* out) const;
    FarmState& s_;
    Fleet& fleet_;
    JobEvents& events_;
    JobLifecycle& life_;
    JobLogs& logs_;
    Scheduler& sched_;
    Views& views_;
};

}  // namespace tessera::coord
