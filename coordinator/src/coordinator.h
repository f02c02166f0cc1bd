// The coordinator's state machine: jobs cut into units (tile x pass), the pass-major
// scheduler with priorities, leases with a TTL, retries and the per-job worker blocklist,
// and the exactly-once merge of returned tiles into each job's accumulation buffer.
// Thread-safe: one lock over the jobs, workers and leases; the gRPC services are thin
// wrappers around it. The state of each concern is its own class, tested alone: a job's
// units (unit_book), the workers (worker_registry), the leases (lease_table), the unit
// rates for sizing (unit_rates); the decisions that need no state are free functions
// (spec_check: validation; scheduler: ranking, sizing, refinement plans; checkpoint: the
// format). The member functions apply them by concern: scheduler.cpp, merger.cpp,
// recovery.cpp (durability), views.cpp (what clients and the dashboard read),
// operations.cpp (operator controls); coordinator.cpp holds the job lifecycle.
#pragma once

#include <grpcpp/support/status.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "job.h"
#include "job_log.h"
#include "job_table.h"
#include "journal.h"
#include "lease_table.h"
#include "retention.h"
#include "scheduler.h"
#include "spec_check.h"
#include "storage_health.h"
#include "store.h"
#include "tessera/accumulator.h"
#include "tessera/error_estimator.h"
#include "tessera/farm/blob_dir.h"
#include "tessera/farm/common.h"
#include "tessera/image.h"
#include "tessera/tiling.h"
#include "tessera/v1/client.pb.h"
#include "tessera/v1/worker.pb.h"
#include "tessera/weighted_tile.h"
#include "tile_check.h"
#include "unit_book.h"
#include "unit_id.h"
#include "unit_rates.h"
#include "worker_registry.h"

namespace tessera::coord {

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
    // without measurements or with 0 here. Each unit costs the coordinator ~0.5 ms of CPU
    // (two RPCs, EXR decode, merge, journal): 64 workers on 5 ms units would need ~6 cores
    // of it, on 3 s units ~21 merges per second, ~1.5% of what one merges (docs/performance.md).
    double unitSeconds = 3.0;
    // Which ended jobs are kept (retention.h); the others go with their files and the blobs
    // no other job uses.
    RetentionPolicy retention;
};

class Coordinator {
public:
    using Clock = std::chrono::steady_clock;

    // Resumes every job the store knows that had not finished (see docs/farm.md, "State").
    Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store);
    ~Coordinator();
    void shutdown();  // wakes every waiter; long polls return empty
    // Checkpoints every running job now (SIGTERM: nothing to replay at the next start).
    void flush();
    // The blob index in the store (called once a blob is on disk).
    void blobStored(const Digest& d);

    farm::BlobDir& blobs() { return blobs_; }
    // Whether workers may fetch blob `d`: not if it is a job's reference (which only the
    // coordinator reads) and no job's scene file.
    bool workersMayFetch(const Digest& d);
    const CoordinatorOptions& options() const { return opts_; }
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
    static constexpr uint32_t kMaxPageSize = 1000;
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
    // Units one LeaseWork or CompleteWork hands out at most, and leases one worker may hold
    // at once (what one heartbeat renews): a worker that asks for more hoards nothing.
    static constexpr uint32_t kMaxUnitsPerCall = 256;
    static constexpr uint32_t kMaxLeasesPerWorker = 1024;
    // Results one CompleteWork may carry (announced at registration).
    static constexpr uint32_t kMaxResultsPerCall = 64;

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
    struct ConvergencePoint {
        double seconds = 0;         // since the job started running
        double spp = 0;             // mean samples per pixel
        double errorEstimate = -1;  // -1: not known (before two passes)
        double relMse = -1;         // against the job's reference; -1: none
    };
    // The rows of the job's convergence log that have an error, in time order.
    grpc::Status convergence(const std::string& id, std::vector<ConvergencePoint>* out);
    // The job's convergence log as CSV (results/JOB.convergence.csv).
    grpc::Status convergenceLog(const std::string& id, std::string* csv);
    // Worker id -> ids of the jobs it is blocklisted from.
    std::map<std::string, std::vector<std::string>> blocklists();
    struct Metrics {
        std::map<v1::JobState, uint64_t> jobsByState;
        uint64_t unitsDone = 0, unitsLeased = 0, unitsPending = 0;
        uint64_t leasesActive = 0, leaseExpiries = 0, duplicatesDropped = 0;
        uint64_t failedAttempts = 0, invalidSamples = 0;
        uint64_t workersRegistered = 0, workersOnline = 0;
        uint64_t merges = 0, tileBytesReceived = 0;
        double mergeSeconds = 0;
        bool storageFailing = false;
        uint64_t storageErrors = 0;
        uint64_t bufferBytesReserved = 0, bufferBytesLimit = 0;
    };
    Metrics metrics();

    // ---- Job and worker control (operations.cpp) ----
    // A failed or cancelled job back to queued; refused for others (FAILED_PRECONDITION).
    grpc::Status retry(const std::string& id, v1::JobInfo* out);
    // Cancels the job if it is queued or running, then forgets it and removes its files;
    // *before receives the state it had.
    grpc::Status remove(const std::string& id, v1::JobState* before);
    grpc::Status units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out);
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
    using Job = coord::Job;
    using Lease = LeaseTable::Lease;

    void pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                   const std::string& worker = "", int unit = -1);
    void setState(Job& j, v1::JobState s, const std::string& message);
    void revokeLeasesOf(Job& j);
    // A failed attempt: the unit goes back to the queue, or the job fails when the unit
    // reached its attempts or no online worker that takes work may take the job any more.
    void failUnit(Job& j, uint32_t unit, const std::string& workerId, const std::string& msg);
    bool anyWorkerMayTake(const Job& j) const;
    // Target-error jobs: after a merge of `tile`, gives passes to the tiles above their target.
    void refine(Job& j, uint32_t tile);
    void scheduleRefinement(Job& j);
    // The job's merge buffers, allocated at its first merge (a queued job holds none).
    ErrorEstimator& buffer(Job& j);
    // A cancelled or failed job's merge so far goes to results/ and its buffers are freed.
    void keepPartial(Job& j);
    // One unit for the worker, by priority and fairness; false: none it may take.
    bool assign(const std::string& workerId, std::string* leaseId, double* deadlineUnix,
                v1::WorkUnit* unit);
    // Up to `n` units (at least one) in one reply, each a lease of its own, within the
    // per-worker bound; returns how many.
    uint32_t grant(const std::string& workerId, uint32_t n, v1::LeaseWorkReply* out);
    // Ends the listed leases that `workerId` holds and requeues their units (no attempt).
    void release(const std::string& workerId,
                 const google::protobuf::RepeatedPtrField<std::string>& leaseIds);
    // One result of a CompleteWork call (the request's own or one of more_results), pointing
    // into the request; tileExr null: a failure, with `error` (null: none given).
    struct ResultIn {
        const std::string* leaseId = nullptr;
        const std::string* tileExr = nullptr;
        const std::string* error = nullptr;
        double renderSeconds = 0, cpuSeconds = 0;
    };
    // What became of it: status not OK when it was refused (unknown lease, not this worker's,
    // cannot be recorded now); else merged, or the note says why not.
    struct ResultOut {
        grpc::Status status;
        bool merged = false;
        std::string note;
    };
    // Records the results of one call: each checked and decoded outside the lock, the sound
    // ones made durable with one journal sync per job, then merged.
    std::vector<ResultOut> completeResults(const std::string& workerId,
                                           const std::vector<ResultIn>& in);
    void persist(Job& j);
    // Returns whether a leading pass completed with it.
    bool mergeTile(Job& j, uint32_t unit, const WeightedTile& tile, const std::string& workerId);
    void openLog(Job& j);
    void logRow(Job& j);
    // The job's reference image, decoded from its blob; throws if it is missing or bad.
    Image loadReference(const v1::JobSpec& s);
    // The same for a job that goes on (resumed, retried): without it, its log has no true error.
    void reloadReference(Job& j);
    std::filesystem::path logPath(const std::string& id) const {
        return resultsDir_ / (id + ".convergence.csv");
    }
    std::filesystem::path jobDir(const std::string& id) const { return jobsDir_ / id; }
    void recover();
    // retention.cpp: what a job has in the state folder; deletes the blobs among
    // `candidates` that no job references and none holds (returns how many); at start, the
    // files and blobs of jobs the coordinator does not know.
    void jobFiles(const Job& j, std::vector<std::filesystem::path>* out) const;
    size_t collectBlobs(const std::set<std::string>& candidates);
    // Pins the spec's blobs until the handle goes (a submission being checked).
    std::shared_ptr<void> pinBlobsOf(const v1::JobSpec& spec);
    void sweepStateFolder();
    BlobHolds blobHolds_;
    uint64_t jobsRetired_ = 0;
    void resume(Job& j);
    // A job whose every unit is merged: its render time ends, its EXR and PNG are written
    // (finish: under the lock, at a restart; finishUnlocked: without it, which it releases
    // and takes back) and it is done, or it waits for the state folder (finishPending).
    struct FinalImage {
        std::filesystem::path exr, png;
        Image image;
        ExrAttributes meta;
    };
    void endRender(Job& j);
    bool beginFinish(Job& j, FinalImage* f);
    static std::string writeFinal(const FinalImage& f);
    void endFinish(Job* j, const FinalImage& f, const std::string& error);
    void finish(Job& j);
    void finishUnlocked(std::unique_lock<std::mutex>& lk, const std::string& id);
    // Snapshot under the lock; the caller writes it with writeCheckpoint() after unlocking.
    // Under the lock only a copy of the buffer is taken: encoding it takes a few times as
    // long, and every call waits for the lock meanwhile.
    struct Snapshot {
        Job* job = nullptr;
        std::vector<bool> merged;
        ErrorEstimator estimator;
        std::shared_ptr<Journal> journal;
        std::vector<std::filesystem::path> obsolete;
    };
    Snapshot snapshot(Job& j);
    void writeCheckpoint(Snapshot& s);
    void checkpointDue(bool all);

    CoordinatorOptions opts_;
    std::unique_ptr<StateStore> store_;
    farm::BlobDir blobs_;
    std::filesystem::path resultsDir_, tmpDir_, jobsDir_;

    std::mutex mu_;
    std::condition_variable workCv_, eventCv_, stopCv_, bufferCv_;
    bool stopping_ = false;
    JobTable jobs_;
    LeaseTable leases_;
    WorkerRegistry workers_;
    uint64_t nextWorker_ = 1;
    std::string instance_;  // random prefix so ids from two coordinator runs never collide
    StorageHealth storage_;
    // Final images and partial results are resolved one at a time: each takes 12 bytes a
    // pixel beyond the job's buffers (counted once in jobMemoryBytes).
    std::mutex resolveMu_;
    void retryPendingFinishes();
    // Merges of cancelled and failed jobs waiting to be written to results/ (keepPartial).
    struct Partial {
        std::string jobId;
        bool adaptive = false;
        ExrAttributes meta;
        ErrorEstimator estimator;
    };
    std::vector<Partial> partials_;
    std::condition_variable partialCv_;
    void writePartials();
    // Waits (up to a minute) while the job's partial image is being written.
    void awaitPartial(std::unique_lock<std::mutex>& lk, const std::string& id);
    std::thread reaper_, checkpointer_;
    // Counters for /metrics.
    uint64_t leaseExpiries_ = 0, merges_ = 0, tileBytes_ = 0;
    double mergeSeconds_ = 0;  // decoding and merging returned tiles
    UnitRates unitRates_;
    static std::string rateKey(const v1::JobSpec& s);
    void noteUnitTime(const Job& j, uint32_t unit, double seconds);
    // operations.cpp: what the unit list shows, the modes by worker name.
    // Ends the worker's leases, their units back in the queue; returns how many.
    uint32_t requeueLeasesOf(const std::string& workerId, const char* reason);
    void fillWorker(const std::string& id, const Worker& w, v1::WorkerInfo* out) const;
    // What fillWorker shows of the leases and blocklists, for every worker in one pass over
    // each: a listing would otherwise scan every lease and job once per worker, under the lock.
    struct WorkerUse {
        uint32_t leases = 0;
        std::set<std::string> jobs, blocklisted;
    };
    std::map<std::string, WorkerUse> workerUse() const;
    void fillWorker(const std::string& id, const Worker& w, const WorkerUse& use,
                    v1::WorkerInfo* out) const;
};

}  // namespace tessera::coord
