#include "lease_table.h"

#include <vector>

namespace tessera::coord {

void LeaseTable::add(Lease l) {
    ++perWorker_[l.workerId];
    std::string id = l.id;
    active_[std::move(id)] = std::move(l);
}

LeaseTable::Lease* LeaseTable::find(const std::string& id) {
    auto it = active_.find(id);
    return it == active_.end() ? nullptr : &it->second;
}

const LeaseTable::Ended* LeaseTable::ended(const std::string& id) const {
    auto it = ended_.find(id);
    return it == ended_.end() ? nullptr : &it->second;
}

size_t LeaseTable::countOf(const std::string& workerId) const {
    auto it = perWorker_.find(workerId);
    return it == perWorker_.end() ? 0 : it->second;
}

void LeaseTable::remember(const Lease& l, bool completed, Clock::time_point now) {
    if (auto w = perWorker_.find(l.workerId); w != perWorker_.end() && --w->second == 0)
        perWorker_.erase(w);
    if (onEnded_) onEnded_(l.workerId);
    if (maxEnded_ == 0) return;
    ended_[l.id] = Ended{l.jobId, l.workerId, l.unit, completed, true, 0, now};
    endOrder_.emplace_back(now, l.id);
    prune(now);
}

void LeaseTable::prune(Clock::time_point now) {
    // Old enough, or beyond the count: the record is bounded however long the process runs.
    while (!endOrder_.empty() &&
           (endOrder_.size() > maxEnded_ || now - endOrder_.front().first > keepFor_)) {
        ended_.erase(endOrder_.front().second);
        endOrder_.pop_front();
    }
}

void LeaseTable::end(const std::string& id, bool completed, Clock::time_point now) {
    auto it = active_.find(id);
    if (it == active_.end()) return;
    remember(it->second, completed, now);
    active_.erase(it);
}

void LeaseTable::markCompleted(const std::string& id) {
    if (auto it = ended_.find(id); it != ended_.end()) it->second.completed = true;
}

void LeaseTable::endMerged(const std::string& id, uint32_t crc, Clock::time_point now) {
    end(id, /*completed=*/true, now);
    if (auto it = ended_.find(id); it != ended_.end()) {
        it->second.completed = true;
        it->second.durable = false;
        it->second.crc = crc;
    }
}

void LeaseTable::markDurable(const std::string& id) {
    if (auto it = ended_.find(id); it != ended_.end()) it->second.durable = true;
}

size_t LeaseTable::forgetJobs(const std::unordered_set<std::string>& jobIds) {
    if (jobIds.empty()) return 0;
    const size_t before = ended_.size();
    std::erase_if(ended_, [&](const auto& e) { return jobIds.count(e.second.jobId) > 0; });
    if (ended_.size() == before) return 0;
    std::erase_if(endOrder_, [&](const auto& e) { return ended_.count(e.second) == 0; });
    return before - ended_.size();
}

void LeaseTable::endIf(const std::function<bool(const Lease&)>& pred,
                       const std::function<void(const Lease&)>& ended, Clock::time_point now) {
    for (auto it = active_.begin(); it != active_.end();) {
        if (!pred(it->second)) {
            ++it;
            continue;
        }
        ended(it->second);
        remember(it->second, false, now);
        it = active_.erase(it);
    }
    prune(now);
}

}  // namespace tessera::coord
