// The merger: a worker's results, each checked against its unit's contract, decoded before
// the farm's lock is taken, then under that lock once appended to the job's journal and
// merged, and synced after it (one sync per journal for a whole call, and by group commit
// for the calls that arrive meanwhile). A worker is told a result is merged only once its
// record is on disk. A job whose units are all in writes its result; a CompleteWork that
// asks for more units gets them.
#pragma once

#include <grpcpp/support/status.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "farm_state.h"
#include "fleet.h"
#include "job.h"
#include "tessera/v1/worker.pb.h"
#include "tessera/weighted_tile.h"
#include "unit_logs.h"

namespace tessera::coord {

class JobLifecycle;
class JobLogs;
class Scheduler;

class Merger {
public:
    Merger(FarmState& s, Fleet& fleet, JobLifecycle& life, JobLogs& logs, Scheduler& sched)
        : s_(s), fleet_(fleet), life_(life), logs_(logs), sched_(sched), unitLogs_(s.resultsDir) {}

    // Takes the farm's lock itself, once: a job's first result also allocates the job's
    // buffers without it, and a job's last one writes the final image without it.
    grpc::Status complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out);
    // The logs the workers sent with their results and failures.
    UnitLogs& unitLogs() { return unitLogs_; }

private:
    // One result of a CompleteWork call (the request's own or one of more_results), pointing
    // into the request; tileExr and guideStats null: a failure, with `error` (null: none
    // given).
    struct ResultIn {
        const std::string* leaseId = nullptr;
        const std::string* tileExr = nullptr;
        const std::string* error = nullptr;
        double renderSeconds = 0, cpuSeconds = 0;
        const std::string* unitLog = nullptr;
        const std::string* guideStats = nullptr;  // a training unit's result
        bool hasResult() const { return tileExr || guideStats; }
    };
    // What became of it: status not OK when it was refused (unknown lease, not this worker's,
    // cannot be recorded now); else merged, or the note says why not.
    struct ResultOut {
        grpc::Status status;
        bool merged = false;
        std::string note;
    };
    // The logs of the results it recorded go into *unitLogs, by job.
    using LogsByJob = std::map<std::string, std::vector<UnitLogEntry>>;
    // A result that needs the farm's lock (merger.cpp).
    struct Incoming;
    // What a call leaves to do once the lock is released: the jobs whose last unit came in
    // (their result is written), and those whose training iteration's last unit came in
    // (their next guide is learnt).
    struct After {
        std::vector<std::string> finishing, learning;
    };

    // The steps of complete(), in order. With the fleet's lock only: the leases, the
    // results that can be answered at once are; the others are returned.
    std::vector<Incoming> lookUp(const std::string& workerId, const std::vector<ResultIn>& in,
                                 std::vector<ResultOut>& out);
    // Without a lock: decodes and checks each tile against its lease's contract.
    static void decode(const std::vector<ResultIn>& in, std::vector<Incoming>& work);
    // With the farm's lock: every result settled (merged and appended, failed, dropped),
    // then the leases given back and the next units granted.
    After settle(std::unique_lock<std::mutex>& lk, const v1::CompleteWorkRequest& req,
                 const std::vector<ResultIn>& in, std::vector<Incoming>& work,
                 std::vector<ResultOut>& out, v1::CompleteWorkReply* reply);
    // Without a lock: syncs each journal once; the results whose records are on disk are
    // merged as far as their workers are told.
    void sync(const std::vector<ResultIn>& in, std::vector<Incoming>& work,
              std::vector<ResultOut>& out);

    // Parts of settle().
    // Allocates the merge buffers of the jobs this call's results are the first of, with the
    // lock released meanwhile, and waits for those other calls allocate.
    void ensureBuffers(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work);
    void settleOne(const std::string& workerId, const ResultIn& in, Incoming& r, ResultOut& out,
                   LogsByJob* unitLogs, After* after);
    // A training unit's result (guide_training.h): its statistics added, or refused as a
    // failed attempt of the worker; nothing is journaled.
    void settleTraining(Job& j, const std::string& workerId, const ResultIn& in, Incoming& r,
                        ResultOut& out, LogsByJob* unitLogs, After* after);
    // Learns job `id`'s next guide without the farm's lock (its iteration's statistics are
    // complete, and no call changes them), then installs it with the lock.
    void learnUnlocked(const std::string& id);
    // Ends the leases of training units the iteration just learnt left behind: their results
    // are dropped as late.
    void endStaleTrainingLeases(const Job& j);
    // A result sent again after its sync failed: journaled once more, not merged again.
    void settleResend(const ResultIn& in, Incoming& r, ResultOut& out);
    // Appends a sound result, merges it; returns whether it was the job's last unit.
    bool mergeResult(Job& j, const std::string& workerId, const ResultIn& in, Incoming& r,
                     ResultOut& out, LogsByJob* unitLogs);
    // Returns whether a leading pass completed with it.
    bool mergeTile(Job& j, uint32_t unit, const WeightedTile& tile, const std::string& workerId);
    // A result answered without being merged: the note says why.
    static void drop(ResultOut& o, std::string note);
    // Keeps the log of an attempt of `unit` that was merged or failed.
    void noteLog(LogsByJob* logs, const Job& j, uint32_t unit, const std::string& workerId,
                 const ResultIn& r, bool failed) const;

    FarmState& s_;
    Fleet& fleet_;
    JobLifecycle& life_;
    JobLogs& logs_;
    Scheduler& sched_;
    UnitLogs unitLogs_;
};

}  // namespace tessera::coord
