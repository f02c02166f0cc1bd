#include "worker_registry.h"

#include <algorithm>

#include "tessera/farm/common.h"

namespace tessera::coord {

double RecentCount::within(uint64_t total, Clock::duration window, Clock::time_point now) {
    if (window <= Clock::duration::zero()) return 0;
    if (total < atStart_) atStart_ = total;
    Clock::duration elapsed = now - start_;
    if (elapsed >= window) {
        // The windows since the last roll share what came in over them.
        previous_ = double(total - atStart_) * (double(window.count()) / double(elapsed.count()));
        start_ = now;
        atStart_ = total;
        elapsed = Clock::duration::zero();
    }
    const double covered = 1.0 - double(elapsed.count()) / double(window.count());
    return double(total - atStart_) + previous_ * std::max(0.0, covered);
}

Worker& WorkerRegistry::add(const WorkerRecord& rec, Clock::time_point now) {
    // Its leases ended when it stopped or expired before it went offline; jobs keep its name
    // in their failures, and a restarted worker's blocklists (by id) start afresh anyway.
    for (auto it = workers_.begin(); it != workers_.end();)
        it = it->second.rec.name == rec.name && it->first != rec.id && !online(it->second, now)
                 ? workers_.erase(it)
                 : std::next(it);
    Worker& w = workers_[rec.id];
    w = Worker();
    w.rec = rec;
    w.lastSeen = now;
    w.lastSeenUnix = farm::nowUnix();
    w.merged = RecentCount(now);
    return w;
}

Worker* WorkerRegistry::find(const std::string& id) {
    auto it = workers_.find(id);
    return it == workers_.end() ? nullptr : &it->second;
}

const Worker* WorkerRegistry::find(const std::string& id) const {
    auto it = workers_.find(id);
    return it == workers_.end() ? nullptr : &it->second;
}

bool WorkerRegistry::touch(const std::string& id, Clock::time_point now) {
    Worker* w = find(id);
    if (!w) return false;
    w->lastSeen = now;
    w->lastSeenUnix = farm::nowUnix();
    return true;
}

const std::string& WorkerRegistry::nameOf(const std::string& id) const {
    const Worker* w = find(id);
    return w ? w->rec.name : id;
}

int WorkerRegistry::threadsOf(const std::string& id) const {
    const Worker* w = find(id);
    return w ? w->rec.threads : 0;
}

bool WorkerRegistry::online(const Worker& w, Clock::time_point now) const {
    return !w.stopped && now - w.lastSeen < offlineAfter_;
}

bool WorkerRegistry::late(const Worker& w, Clock::duration ttl, Clock::time_point now) const {
    return online(w, now) && w.polling == 0 && now - w.lastSeen >= ttl;
}

bool WorkerRegistry::superseded(const std::string& id, const Worker& w) const {
    for (const auto& [other, o] : workers_)
        if (other != id && o.rec.name == w.rec.name && o.lastSeen > w.lastSeen) return true;
    return false;
}

uint32_t WorkerRegistry::onlineCount(Clock::time_point now) const {
    uint32_t n = 0;
    for (const auto& [id, w] : workers_) n += online(w, now) ? 1 : 0;
    return n;
}

uint32_t WorkerRegistry::onlineThreads(Clock::time_point now) const {
    uint32_t n = 0;
    for (const auto& [id, w] : workers_)
        if (online(w, now)) n += uint32_t(std::max(1, w.rec.threads));
    return n;
}

double WorkerRegistry::mergedWithin(const std::string& id, Clock::duration window,
                                    Clock::time_point now) {
    Worker* w = find(id);
    return w ? w->merged.within(w->done, window, now) : 0.0;
}

std::vector<std::string> WorkerRegistry::wentOffline(Clock::time_point now) {
    std::vector<std::string> gone;
    for (auto& [id, w] : workers_) {
        const bool on = online(w, now);
        if (w.wasOnline && !on) gone.push_back(id);
        w.wasOnline = on;
    }
    return gone;
}

std::vector<std::string> WorkerRegistry::match(const std::string& idOrName) const {
    if (workers_.count(idOrName)) return {idOrName};
    std::vector<std::string> ids;
    for (const auto& [id, w] : workers_)
        if (w.rec.name == idOrName) ids.push_back(id);
    return ids;
}

v1::WorkerMode WorkerRegistry::modeOf(const std::string& name) const {
    auto m = modes_.find(name);
    return m == modes_.end() ? v1::WORKER_MODE_ACTIVE : m->second;
}

void WorkerRegistry::setMode(const std::string& name, v1::WorkerMode mode) {
    if (mode == v1::WORKER_MODE_ACTIVE)
        modes_.erase(name);
    else
        modes_[name] = mode;
}

bool WorkerRegistry::takesWork(const std::string& id) const {
    const Worker* w = find(id);
    return !w || (!w->stopped && modeOf(w->rec.name) == v1::WORKER_MODE_ACTIVE);
}

}  // namespace tessera::coord
