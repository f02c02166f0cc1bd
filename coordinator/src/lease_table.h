// The leases handed to workers: the active ones with their deadlines, and a bounded record
// of the leases that ended (completed, failed, expired or revoked), so that a late or
// repeated CompleteWork gets a precise answer instead of "unknown lease". The record keeps
// a lease for at least `keepFor` after it ended and at most `maxEnded` leases in all: an
// older one is forgotten, and a result for it is refused as unknown (the worker drops it),
// which is what a lease of a job that no longer exists gets as well.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include "tile_check.h"

namespace tessera::coord {

class LeaseTable {
public:
    using Clock = std::chrono::steady_clock;

    struct Lease {
        std::string id, jobId, workerId;
        uint32_t unit = 0;
        Clock::time_point deadline;
        // What its result must be, fixed when it was granted: a result is decoded against it
        // before the farm's lock is taken.
        TileContract contract;
    };
    // What is known of a lease that is not active.
    struct Ended {
        std::string jobId, workerId;
        uint32_t unit = 0;
        bool completed = false;  // a result or failure for it was already answered
        // Its result was merged, and its journal record is not known to be on disk: the
        // worker is told to send it again, which is then journaled once more, not merged.
        bool durable = true;
        uint32_t crc = 0;  // of that result, so that only the same bytes count as it
        Clock::time_point at;
    };

    explicit LeaseTable(std::chrono::milliseconds keepFor = std::chrono::minutes(10),
                        size_t maxEnded = 200000)
        : keepFor_(keepFor), maxEnded_(maxEnded) {}

    void add(Lease l);
    Lease* find(const std::string& id);
    const Ended* ended(const std::string& id) const;
    // Ends the active lease `id`; `completed`: its result or failure was answered.
    void end(const std::string& id, bool completed, Clock::time_point now = Clock::now());
    // A result arrived for an ended lease: later ones are answered "already completed".
    void markCompleted(const std::string& id);
    // Ends the active lease `id` as completed by a merged result (checksum `crc`) whose
    // journal record is not yet durable; markDurable says when it is.
    void endMerged(const std::string& id, uint32_t crc, Clock::time_point now = Clock::now());
    void markDurable(const std::string& id);
    // Forgets the ended leases of jobs that no longer exist (retention removed them): their
    // records would otherwise outlive the jobs by `keepFor`, a memory that grows with the
    // units a busy farm merges. A late result for one is then refused as unknown. Returns
    // how many were forgotten.
    size_t forgetJobs(const std::unordered_set<std::string>& jobIds);
    // Ends every active lease for which `pred` holds, calling `ended` on each first (the
    // leases end uncompleted: their results may still arrive late).
    void endIf(const std::function<bool(const Lease&)>& pred,
               const std::function<void(const Lease&)>& ended,
               Clock::time_point now = Clock::now());

    // Called with the worker's id whenever one of its active leases ends (null: nothing).
    void onEnded(std::function<void(const std::string& workerId)> f) { onEnded_ = std::move(f); }

    size_t activeCount() const { return active_.size(); }
    size_t endedCount() const { return ended_.size(); }
    const std::map<std::string, Lease>& active() const { return active_; }
    // Active leases of one worker, without a scan of all of them.
    size_t countOf(const std::string& workerId) const;

private:
    void remember(const Lease& l, bool completed, Clock::time_point now);
    void prune(Clock::time_point now);

    std::chrono::milliseconds keepFor_;
    size_t maxEnded_;
    std::map<std::string, Lease> active_;
    std::unordered_map<std::string, uint32_t> perWorker_;
    std::unordered_map<std::string, Ended> ended_;
    std::deque<std::pair<Clock::time_point, std::string>> endOrder_;  // oldest first
    std::function<void(const std::string&)> onEnded_;
};

}  // namespace tessera::coord
