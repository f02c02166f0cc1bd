// The jobs' events (job_events.h).
#include "job_events.h"

#include "tessera/farm/common.h"

namespace tessera::coord {

using Guard = std::lock_guard<std::mutex>;

void JobEvents::open(const std::string& jobId, bool ended) {
    Guard g(mu_);
    auto [it, fresh] = logs_.try_emplace(jobId);
    if (fresh) it->second.ended = ended;
}

void JobEvents::push(const std::string& jobId, v1::WatchJobReply e) {
    {
        Guard g(mu_);
        Log& log = logs_[jobId];
        log.ended = farm::isTerminal(e.state());
        log.events.push(std::move(e));
    }
    cv_.notify_all();
}

void JobEvents::erase(const std::string& jobId) {
    {
        Guard g(mu_);
        logs_.erase(jobId);
    }
    cv_.notify_all();
}

void JobEvents::stop() {
    {
        Guard g(mu_);
        stopping_ = true;
    }
    cv_.notify_all();
}

JobEvents::Wait JobEvents::wait(const std::string& jobId, uint64_t after, Clock::time_point until,
                                std::vector<v1::WatchJobReply>* out) {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
        auto it = logs_.find(jobId);
        if (it == logs_.end()) return Wait::Deleted;
        const Log& log = it->second;
        if (log.events.hasAfter(after)) {
            log.events.since(after, out);
            return log.ended ? Wait::Ended : Wait::Events;
        }
        if (log.ended) return Wait::Ended;
        if (stopping_) return Wait::Stopping;
        if (cv_.wait_until(lk, until) == std::cv_status::timeout) return Wait::TimedOut;
    }
}

}  // namespace tessera::coord
