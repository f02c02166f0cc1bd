// The jobs' events for their watchers (WatchJob), each job's in an EventLog, under a lock of
// their own. A watcher waits on this lock's condition variable, not on the farm's lock: the
// merges that push an event a unit never queue behind the watchers they wake, and a watcher
// woken by an event of another job costs no turn of the farm's lock.
//
// The lock is a leaf, as the fleet's (fleet.h): it may be taken with or without the farm's
// lock, always after it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "event_log.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class JobEvents {
public:
    using Clock = std::chrono::steady_clock;

    // The job's log, created if it has none: `ended` says whether the job has ended (the
    // latest event's state says so once it has events).
    void open(const std::string& jobId, bool ended);
    // Appends `e` under the job's next sequence number and wakes its watchers.
    void push(const std::string& jobId, v1::WatchJobReply e);
    // The job was deleted: its watchers are told so.
    void erase(const std::string& jobId);
    // The coordinator stops: every watcher returns.
    void stop();

    enum class Wait { Events, Ended, TimedOut, Deleted, Stopping };
    // Events of the job with sequence > `after` into *out; waits until there is one, the job
    // has ended (Ended, also with the last events), `until` passes, it is deleted or the
    // coordinator stops.
    Wait wait(const std::string& jobId, uint64_t after, Clock::time_point until,
              std::vector<v1::WatchJobReply>* out);

private:
    struct Log {
        EventLog events;
        bool ended = false;
    };
    std::mutex mu_;
    std::condition_variable cv_;
    std::unordered_map<std::string, Log> logs_;
    bool stopping_ = false;
};

}  // namespace tessera::coord
