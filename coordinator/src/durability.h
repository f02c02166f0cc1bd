// Durability: a running job's merge buffer is checkpointed now and then (its journal makes
// every merge durable meanwhile), and at start every job the store knows that had not ended
// is resumed from its checkpoint and journals (docs/farm.md, "State").
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <vector>

#include "farm_state.h"
#include "job.h"
#include "journal.h"

namespace tessera::coord {

class JobLifecycle;
class JobLogs;
class Scheduler;

class Durability {
public:
    Durability(FarmState& s, JobLifecycle& life, JobLogs& logs, Scheduler& sched)
        : s_(s), life_(life), logs_(logs), sched_(sched) {}

    // With s.mu held. At start: the jobs of the store, the unfinished ones resumed.
    void recover();
    // Checkpoints the running jobs that are due (all: every one that changed), each written
    // without the lock.
    void checkpointDue(std::unique_lock<std::mutex>& lk, bool all);

private:
    // Taken under the lock, written after: under the lock only a copy of the buffer is
    // taken, as encoding it takes a few times as long and every call waits for the lock.
    struct Snapshot {
        Job* job = nullptr;
        std::vector<bool> merged;
        job::JobImage image;
        std::shared_ptr<Journal> journal;
        std::vector<std::filesystem::path> obsolete;
    };
    Snapshot snapshot(Job& j);
    void writeCheckpoint(std::unique_lock<std::mutex>& lk, Snapshot& s);
    void resume(Job& j);
    // What the job's units showed (job_history.h): for an ended job all of it, for a running
    // one who rendered the units it merged. And each unit's failed attempts.
    void restoreHistory(Job& j, bool ended);
    void restoreFailures(Job& j);

    FarmState& s_;
    JobLifecycle& life_;
    JobLogs& logs_;
    Scheduler& sched_;
};

}  // namespace tessera::coord
