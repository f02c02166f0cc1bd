// The merger: a worker's results, each checked against its unit's contract, decoded outside
// the lock, made durable in the job's journal (one sync per journal for a whole call, and by
// group commit for the calls that arrive meanwhile) and merged exactly once. A job whose
// units are all in writes its result; a CompleteWork that asks for more units gets them.
#pragma once

#include <grpcpp/support/status.h>

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "farm_state.h"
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
    Merger(FarmState& s, JobLifecycle& life, JobLogs& logs, Scheduler& sched)
        : s_(s), life_(life), logs_(logs), sched_(sched), unitLogs_(s.resultsDir) {}

    // With s.mu held; released while the results are decoded, synced and the final images
    // written. Merges or records the results; with want_units, the reply also carries the
    // next units.
    grpc::Status complete(std::unique_lock<std::mutex>& lk, const v1::CompleteWorkRequest& req,
                          v1::CompleteWorkReply* out);
    // The logs the workers sent with their results and failures.
    UnitLogs& unitLogs() { return unitLogs_; }

private:
    // One result of a CompleteWork call (the request's own or one of more_results), pointing
    // into the request; tileExr null: a failure, with `error` (null: none given).
    struct ResultIn {
        const std::string* leaseId = nullptr;
        const std::string* tileExr = nullptr;
        const std::string* error = nullptr;
        double renderSeconds = 0, cpuSeconds = 0;
        const std::string* unitLog = nullptr;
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
    std::vector<ResultOut> completeResults(std::unique_lock<std::mutex>& lk,
                                           const std::string& workerId,
                                           const std::vector<ResultIn>& in, LogsByJob* unitLogs);
    // A result that is decoded and, if sound, made durable and merged (merger.cpp).
    struct Incoming;
    // The steps of completeResults, in order. Under the lock: the results that can be
    // answered at once are, the others are returned to be decoded.
    std::vector<Incoming> admitResults(const std::string& workerId, const std::vector<ResultIn>& in,
                                       std::vector<ResultOut>& out, LogsByJob* unitLogs);
    // Without the lock: decodes and checks each tile, allocates the merge buffers it needs.
    static void decodeResults(const std::vector<ResultIn>& in, std::vector<Incoming>& work);
    // Under the lock: installs this call's buffers, then waits for those of other calls.
    void installBuffers(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work);
    // Under the lock: appends each sound result to its job's journal (not yet synced).
    void appendResults(const std::string& workerId, const std::vector<ResultIn>& in,
                       std::vector<Incoming>& work, std::vector<ResultOut>& out,
                       LogsByJob* unitLogs);
    // Syncs each journal once, with the lock released meanwhile.
    void syncJournals(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work);
    // Under the lock: merges the durable results; returns the jobs whose last unit came in.
    std::vector<std::string> mergeResults(const std::string& workerId,
                                          const std::vector<ResultIn>& in,
                                          std::vector<Incoming>& work, std::vector<ResultOut>& out,
                                          LogsByJob* unitLogs);
    // Merges one durable result; returns whether it was the job's last unit.
    bool mergeRecorded(Job& j, const Incoming& r, const std::string& workerId, const ResultIn& in,
                       ResultOut& out, LogsByJob* unitLogs);
    // A result answered without being merged: the note says why.
    static void drop(ResultOut& o, std::string note);
    // Keeps the log of an attempt of `unit` that was merged or failed.
    void noteLog(LogsByJob* logs, const Job& j, uint32_t unit, const std::string& workerId,
                 const ResultIn& r, bool failed) const;
    // Returns whether a leading pass completed with it.
    bool mergeTile(Job& j, uint32_t unit, const WeightedTile& tile, const std::string& workerId);

    FarmState& s_;
    JobLifecycle& life_;
    JobLogs& logs_;
    Scheduler& sched_;
    UnitLogs unitLogs_;
};

}  // namespace tessera::coord
