// What the coordinator's managers share under the farm's lock: the jobs, the store and the
// state folder, the wake-ups of the threads that wait on them, and the counters for
// /metrics. Plain data: the behaviour is the managers' (JobLifecycle, Scheduler, Merger,
// Durability, Views, Operations, JobLogs, StateFolder). The workers and their leases are
// not here: the Fleet (fleet.h) keeps them under a lock of its own.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "job_table.h"
#include "retention.h"
#include "spec_check.h"
#include "storage_health.h"
#include "store.h"
#include "tessera/farm/blob_dir.h"
#include "tessera/farm/common.h"
#include "tessera/job/job_image.h"
#include "unit_rates.h"

namespace tessera::coord {

using Clock = std::chrono::steady_clock;

struct CoordinatorOptions {
    Limits limits;
    uint64_t maxMessageBytes = farm::kMaxMessageBytes;  // largest request accepted
    std::filesystem::path stateDir;
    std::chrono::milliseconds leaseTtl{15000};
    // Ended leases are remembered (for precise answers to late results) at least this long
    // after they ended, at most this many in all: the lease table stays bounded.
    std::chrono::milliseconds endedLeaseKeep{600000};
    size_t maxEndedLeases = 200000;
    int maxAttempts = 3;     // failures of one unit before the job fails
    int blocklistAfter = 3;  // failed units of a job before a worker gets no more of it
    uint64_t maxUnitsPerJob = 4'000'000;
    // A running job's buffer is checkpointed this often (when it changed), or sooner once
    // its journal holds this many bytes; the journal makes every merge durable meanwhile.
    std::chrono::milliseconds checkpointEvery{30000};
    uint64_t checkpointJournalBytes = uint64_t(256) << 20;
    bool fsync = true;  // off only in benchmarks that measure the merge itself
    // Tests: what journals and the storage probe call instead of fdatasync (0 or -1 + errno),
    // to make the disk fail for a while.
    int (*syncFunction)(int fd) = nullptr;
    // A uniform job whose client left pass_spp at 0 gets passes sized so that one unit lasts
    // about this long on a worker, from the render times workers reported for earlier units
    // of the same scene (else of any scene); never finer than about 8 passes, the default
    // without measurements or with 0 here. Each unit costs the coordinator CPU of its own
    // (two RPCs, EXR decode, merge, journal): units of a few seconds keep that cost a small
    // share of what one coordinator can merge (docs/performance.md has the figures).
    double unitSeconds = 3.0;
    // Which ended jobs are kept (retention.h); the others go with their files and the blobs
    // no other job uses.
    RetentionPolicy retention;
};

// A cancelled or failed job's merge so far, waiting to be written to results/ without the
// lock (JobLifecycle::keepPartial, writePartials).
struct PartialImage {
    std::string jobId;
    bool adaptive = false;
    ExrAttributes meta;
    job::JobImage merged;
};

// Takes the lock back when it goes out of scope: for functions that release it for slow
// work and must return with it held on every path.
class Relock {
public:
    explicit Relock(std::unique_lock<std::mutex>& lk) : lk_(lk) {}
    ~Relock() {
        if (!lk_.owns_lock()) lk_.lock();
    }
    Relock(const Relock&) = delete;
    Relock& operator=(const Relock&) = delete;

private:
    std::unique_lock<std::mutex>& lk_;
};

struct FarmState {
    FarmState(CoordinatorOptions o, std::unique_ptr<StateStore> s);

    std::filesystem::path logPath(const std::string& id) const {
        return resultsDir / (id + ".convergence.csv");
    }
    std::filesystem::path jobDir(const std::string& id) const { return jobsDir / id; }

    CoordinatorOptions opts;
    std::unique_ptr<StateStore> store;
    farm::BlobDir blobs;
    std::filesystem::path resultsDir, tmpDir, jobsDir;
    std::string instance;  // random prefix so ids from two coordinator runs never collide

    // The farm's lock: guards everything below. resolveMu is taken before it, never after: final
    // images, partial results and previews are resolved one at a time, as each takes 12 bytes a
    // pixel beyond the job's buffers (counted once in jobMemoryBytes).
    std::mutex mu, resolveMu;
    // workCv: units to hand out (long polls); stopCv: the checkpointer's work (partial
    // images) or stopping; bufferCv: a job's merge buffers allocated; partialCv: a partial
    // image written.
    std::condition_variable workCv, stopCv, bufferCv, partialCv;
    bool stopping = false;

    JobTable jobs;
    StorageHealth storage;
    UnitRates unitRates;
    BlobHolds blobHolds;
    std::vector<PartialImage> partials;

    // Counters for /metrics.
    uint64_t merges = 0, tileBytes = 0, jobsRetired = 0;
    double mergeSeconds = 0;  // decoding and merging returned tiles
};

}  // namespace tessera::coord
