// The fleet: the workers this coordinator run knows and the leases they hold, under a lock
// of their own. The Scheduler decides who gets which unit; the fleet keeps what it decided,
// and answers the other managers' questions about workers and leases without the farm's
// lock (farm_state.h), so that heartbeats, registrations and the lookups of a CompleteWork
// never wait for a merge.
//
// Its lock is a leaf: it is held only while these tables are read or changed, never while
// another lock is taken or another manager is called. It may be taken with or without the
// farm's lock, always after it. The callbacks of read() and change() run under it and must
// keep to that rule.
#pragma once

#include <google/protobuf/repeated_ptr_field.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "lease_table.h"
#include "tessera/v1/worker.pb.h"
#include "worker_registry.h"

namespace tessera::coord {

class Fleet {
public:
    using Clock = std::chrono::steady_clock;
    using Lease = LeaseTable::Lease;

    // `offlineAfter`: a worker not seen for that long is offline. Ended leases are remembered
    // for at least `endedKeep`, at most `maxEnded` of them. `workCv` is told when a lease of a
    // worker whose long poll waits for room ends (with the farm's lock held by the caller that
    // ends it, so that the wake-up cannot be missed).
    Fleet(std::chrono::milliseconds offlineAfter, std::chrono::milliseconds endedKeep,
          size_t maxEnded, std::condition_variable& workCv);
    ~Fleet();
    Fleet(const Fleet&) = delete;
    Fleet& operator=(const Fleet&) = delete;

    // ---- Workers ----
    // Registers `rec` with the id it carries (the caller makes it unique), seen now.
    void add(const WorkerRecord& rec, const HostFacts& host);
    // The worker called: seen now. False if it is not known (it must register again).
    bool touch(const std::string& id);
    bool has(const std::string& id) const;
    // Its name, or the id itself for a worker that is not known.
    std::string nameOf(const std::string& id) const;
    int threadsOf(const std::string& id) const;
    bool takesWork(const std::string& id) const;
    uint32_t onlineCount() const;
    uint32_t onlineThreads() const;
    // A merged or failed unit of the worker, for its record and lease bound.
    void noteDone(const std::string& id);
    void noteFailed(const std::string& id);
    // The workers that went offline since the previous call.
    std::vector<std::string> wentOffline();

    // ---- Leases ----
    void addLease(Lease l);
    // What is known of a lease: active (*active set), ended (*ended set), or neither.
    bool find(const std::string& id, Lease* active, LeaseTable::Ended* ended) const;
    bool active(const std::string& id) const;
    // Ends the active lease; `completed`: its result or failure was answered.
    void end(const std::string& id, bool completed);
    // Ends it, or marks it completed if it had already ended.
    void endCompleted(const std::string& id);
    // Its result was merged but is not on disk yet (see LeaseTable::endMerged).
    void endMerged(const std::string& id, uint32_t crc);
    void markDurable(const std::vector<std::string>& ids);
    // Ends the active leases `pred` picks (evaluated under the fleet's lock) and returns them.
    std::vector<Lease> endIf(const std::function<bool(const Lease&)>& pred);
    size_t leasesOf(const std::string& workerId) const;
    size_t forgetJobs(const std::unordered_set<std::string>& jobIds);
    // Leases that expired so far (for /metrics).
    void countExpired(uint64_t n);
    uint64_t expired() const;
    // The leases `req` lists get a new deadline if `workerId` holds them; the others are
    // revoked (added to `revoked`). False if the worker is not known. `req.worker_id()` is
    // not read: a heartbeat carried by a CompleteWork is the caller's.
    bool heartbeat(const std::string& workerId, const v1::HeartbeatRequest& req,
                   Clock::duration ttl, google::protobuf::RepeatedPtrField<std::string>* revoked);

    // ---- Long polls ----
    // A long poll of the worker waits for one of its leases to end (+1) or stopped (-1).
    void waitForRoom(const std::string& workerId, int delta);
    // A long poll of the worker starts (+1) or ends (-1): a worker waiting is heard from.
    void polling(const std::string& workerId, int delta);

    // Both tables, read under the fleet's lock.
    template <class F>
    decltype(auto) read(F&& f) const {
        std::lock_guard<std::mutex> g(mu_);
        return f(std::as_const(workers_), std::as_const(leases_));
    }
    // Both tables, changed under the fleet's lock: for the Scheduler, whose decisions they are.
    template <class F>
    decltype(auto) change(F&& f) {
        std::lock_guard<std::mutex> g(mu_);
        return f(workers_, leases_);
    }

private:
    mutable std::mutex mu_;
    WorkerRegistry workers_;
    LeaseTable leases_;
    // Workers in a long poll that waits for one of their leases to end, and how many polls.
    std::unordered_map<std::string, uint32_t> waitingForRoom_;
    uint64_t expired_ = 0;
    std::condition_variable& workCv_;
};

}  // namespace tessera::coord
