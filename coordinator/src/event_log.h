// A job's events for its watchers (WatchJob): numbered from 1 in the order they happened, of
// which the latest `keep` are held. Every event carries the job's cumulative progress, so a
// watcher that starts late, or falls behind by more than that, loses nothing but the detail
// of old unit completions; without the bound, a job of millions of units would hold an
// event per unit for as long as it is kept.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class EventLog {
public:
    static constexpr size_t kKeep = 8192;

    explicit EventLog(size_t keep = kKeep) : keep_(keep ? keep : 1) {}

    // The sequence number the next event gets.
    uint64_t nextSequence() const { return dropped_ + events_.size() + 1; }
    // Appends `e` under the next sequence number; the oldest event goes beyond the bound.
    void push(v1::WatchJobReply e) {
        e.set_sequence(nextSequence());
        events_.push_back(std::move(e));
        if (events_.size() > keep_) {
            events_.pop_front();
            ++dropped_;
        }
    }
    // Whether an event with a sequence number above `after` is held.
    bool hasAfter(uint64_t after) const { return after + 1 < nextSequence(); }
    // The held events with sequence numbers above `after`, oldest first.
    void since(uint64_t after, std::vector<v1::WatchJobReply>* out) const {
        const uint64_t from = after > dropped_ ? after - dropped_ : 0;
        for (uint64_t i = from; i < events_.size(); ++i) out->push_back(events_[size_t(i)]);
    }
    size_t size() const { return events_.size(); }

private:
    size_t keep_;
    uint64_t dropped_ = 0;
    std::deque<v1::WatchJobReply> events_;
};

}  // namespace tessera::coord
