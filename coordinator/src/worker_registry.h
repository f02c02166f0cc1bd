// The workers this coordinator run knows: who registered, when each was last seen, what it
// did, whether it is online, and the operator's mode per worker name (kept across a
// worker's re-registration under the same name). Not thread-safe: the fleet's lock
// covers it.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "store.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

// How many of a running count fell within about the last `window`, from the count as it is
// each time it is asked: two fixed windows, the previous one weighed by how much of it the
// sliding window still covers (a count asked for seldom is spread over the time between).
class RecentCount {
public:
    using Clock = std::chrono::steady_clock;

    explicit RecentCount(Clock::time_point start = Clock::now()) : start_(start) {}
    double within(uint64_t total, Clock::duration window, Clock::time_point now);

private:
    Clock::time_point start_;
    uint64_t atStart_ = 0;
    double previous_ = 0;
};

// Its machine as the worker said at registration (not saved: a worker registers again).
struct HostFacts {
    std::string hostName, cpuModel, isa;
    int cores = 0;
    double load = -1;  // the latest one-minute load average; < 0: not known
    std::vector<std::string> tags;
};

struct Worker {
    WorkerRecord rec;
    HostFacts host;
    uint32_t polling = 0;  // its long polls waiting in the coordinator now
    std::chrono::steady_clock::time_point lastSeen;
    double lastSeenUnix = 0;
    uint32_t done = 0, failed = 0;
    bool stopped = false;   // deregistered
    RecentCount merged;     // of `done`, for its lease bound
    bool wasOnline = true;  // as of the last wentOffline()
};

class WorkerRegistry {
public:
    using Clock = std::chrono::steady_clock;

    // A worker not seen for `offlineAfter` is offline (its leases expire well before).
    explicit WorkerRegistry(std::chrono::milliseconds offlineAfter) : offlineAfter_(offlineAfter) {}

    // Registers `rec` (its id set by the caller), seen now. A record of the same name that is
    // no longer online (a worker restarted under its name) is forgotten: one row per worker.
    Worker& add(const WorkerRecord& rec, Clock::time_point now = Clock::now());
    Worker* find(const std::string& id);
    const Worker* find(const std::string& id) const;
    bool has(const std::string& id) const { return workers_.count(id) > 0; }
    // The worker called: seen now. False if it is not known (it must register again).
    bool touch(const std::string& id, Clock::time_point now = Clock::now());
    // Its name, or the id itself for a worker that is not known.
    const std::string& nameOf(const std::string& id) const;
    int threadsOf(const std::string& id) const;

    bool online(const Worker& w, Clock::time_point now = Clock::now()) const;
    // Online but silent for longer than `ttl` (a lease's life) outside a long poll: its
    // leases have expired, and it is probably dead.
    bool late(const Worker& w, Clock::duration ttl, Clock::time_point now = Clock::now()) const;
    // Whether a newer record of its name exists (an older one is then not listed).
    bool superseded(const std::string& id, const Worker& w) const;
    uint32_t onlineCount(Clock::time_point now = Clock::now()) const;
    // The render threads of the online workers.
    uint32_t onlineThreads(Clock::time_point now = Clock::now()) const;
    size_t size() const { return workers_.size(); }
    const std::map<std::string, Worker>& all() const { return workers_; }

    // Units the worker merged over about the last `window`; 0 for a worker not known.
    double mergedWithin(const std::string& id, Clock::duration window,
                        Clock::time_point now = Clock::now());
    // The workers that were online at the previous call (or at registration) and are not now:
    // stopped, or not seen for too long.
    std::vector<std::string> wentOffline(Clock::time_point now = Clock::now());

    // The id itself if a worker has it, else every worker of that name.
    std::vector<std::string> match(const std::string& idOrName) const;
    // Modes by worker name; a worker not known takes work (it is refused elsewhere).
    v1::WorkerMode modeOf(const std::string& name) const;
    void setMode(const std::string& name, v1::WorkerMode mode);
    // Active and not deregistered.
    bool takesWork(const std::string& id) const;

private:
    std::chrono::milliseconds offlineAfter_;
    std::map<std::string, Worker> workers_;
    std::map<std::string, v1::WorkerMode> modes_;  // by worker name; absent: active
};

}  // namespace tessera::coord
