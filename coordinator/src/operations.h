// Job and worker control for operators (the CLI's retry/delete/worker commands and the
// dashboard's buttons): retrying and deleting jobs, worker modes (drain, disable) and
// blocklists.
#pragma once

#include <grpcpp/support/status.h>

#include <mutex>
#include <string>
#include <vector>

#include "farm_state.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class JobLifecycle;
class JobLogs;
class Scheduler;
class Views;

class Operations {
public:
    Operations(FarmState& s, JobLifecycle& life, JobLogs& logs, Scheduler& sched, Views& views)
        : s_(s), life_(life), logs_(logs), sched_(sched), views_(views) {}

    // Every function is called with s.mu held; remove releases it while it waits for the
    // job's merges and checkpoint and while it deletes the files.

    // A failed or cancelled job back to queued; refused for others (FAILED_PRECONDITION).
    grpc::Status retry(const std::string& id, v1::JobInfo* out);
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
    FarmState& s_;
    JobLifecycle& life_;
    JobLogs& logs_;
    Scheduler& sched_;
    Views& views_;
};

}  // namespace tessera::coord
