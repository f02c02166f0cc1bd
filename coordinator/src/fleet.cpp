// The fleet (fleet.h): workers and leases under their own leaf lock.
#include "fleet.h"

#include <cmath>

namespace tessera::coord {

using Guard = std::lock_guard<std::mutex>;

Fleet::Fleet(std::chrono::milliseconds offlineAfter, std::chrono::milliseconds endedKeep,
             size_t maxEnded, std::condition_variable& workCv)
    : workers_(offlineAfter), leases_(endedKeep, maxEnded), workCv_(workCv) {
    // A long poll at its worker's bound has room again when one of its leases ends, however
    // it ends (merged, failed, given back, expired, revoked). Called under mu_.
    leases_.onEnded([this](const std::string& workerId) {
        if (waitingForRoom_.count(workerId)) workCv_.notify_all();
    });
}

Fleet::~Fleet() { leases_.onEnded(nullptr); }

void Fleet::add(const WorkerRecord& rec, const HostFacts& host) {
    Guard g(mu_);
    workers_.add(rec).host = host;
}

bool Fleet::touch(const std::string& id) {
    Guard g(mu_);
    return workers_.touch(id);
}

bool Fleet::has(const std::string& id) const {
    Guard g(mu_);
    return workers_.has(id);
}

std::string Fleet::nameOf(const std::string& id) const {
    Guard g(mu_);
    return workers_.nameOf(id);
}

int Fleet::threadsOf(const std::string& id) const {
    Guard g(mu_);
    return workers_.threadsOf(id);
}

bool Fleet::takesWork(const std::string& id) const {
    Guard g(mu_);
    return workers_.takesWork(id);
}

uint32_t Fleet::onlineCount() const {
    Guard g(mu_);
    return workers_.onlineCount();
}

uint32_t Fleet::onlineThreads() const {
    Guard g(mu_);
    return workers_.onlineThreads();
}

void Fleet::noteDone(const std::string& id) {
    Guard g(mu_);
    if (Worker* w = workers_.find(id)) ++w->done;
}

void Fleet::noteFailed(const std::string& id) {
    Guard g(mu_);
    if (Worker* w = workers_.find(id)) ++w->failed;
}

std::vector<std::string> Fleet::wentOffline() {
    Guard g(mu_);
    return workers_.wentOffline();
}

void Fleet::addLease(Lease l) {
    Guard g(mu_);
    leases_.add(std::move(l));
}

bool Fleet::find(const std::string& id, Lease* active, LeaseTable::Ended* ended) const {
    Guard g(mu_);
    // A const table has no mutable find: the active lease is read through the map.
    if (auto it = leases_.active().find(id); it != leases_.active().end()) {
        *active = it->second;
        return true;
    }
    if (const LeaseTable::Ended* e = leases_.ended(id)) {
        *ended = *e;
        return true;
    }
    return false;
}

bool Fleet::active(const std::string& id) const {
    Guard g(mu_);
    return leases_.active().count(id) > 0;
}

void Fleet::end(const std::string& id, bool completed) {
    Guard g(mu_);
    leases_.end(id, completed);
}

void Fleet::endCompleted(const std::string& id) {
    Guard g(mu_);
    leases_.end(id, /*completed=*/true);
    leases_.markCompleted(id);
}

void Fleet::endMerged(const std::string& id, uint32_t crc) {
    Guard g(mu_);
    leases_.endMerged(id, crc);
}

void Fleet::markDurable(const std::vector<std::string>& ids) {
    Guard g(mu_);
    for (const std::string& id : ids) leases_.markDurable(id);
}

std::vector<Fleet::Lease> Fleet::endIf(const std::function<bool(const Lease&)>& pred) {
    std::vector<Lease> out;
    Guard g(mu_);
    leases_.endIf(pred, [&](const Lease& l) { out.push_back(l); });
    return out;
}

size_t Fleet::leasesOf(const std::string& workerId) const {
    Guard g(mu_);
    return leases_.countOf(workerId);
}

void Fleet::countExpired(uint64_t n) {
    Guard g(mu_);
    expired_ += n;
}

uint64_t Fleet::expired() const {
    Guard g(mu_);
    return expired_;
}

size_t Fleet::forgetJobs(const std::unordered_set<std::string>& jobIds) {
    Guard g(mu_);
    return leases_.forgetJobs(jobIds);
}

bool Fleet::heartbeat(const std::string& workerId, const v1::HeartbeatRequest& req,
                      Clock::duration ttl,
                      google::protobuf::RepeatedPtrField<std::string>* revoked) {
    Guard g(mu_);
    if (!workers_.touch(workerId)) return false;
    if (req.load() != 0 && std::isfinite(req.load()))
        workers_.find(workerId)->host.load = req.load() < 0 ? -1 : req.load();
    const auto deadline = Clock::now() + ttl;
    for (const std::string& id : req.lease_ids()) {
        Lease* l = leases_.find(id);
        if (!l || l->workerId != workerId)
            revoked->Add()->assign(id);
        else
            l->deadline = deadline;
    }
    return true;
}

void Fleet::waitForRoom(const std::string& workerId, int delta) {
    Guard g(mu_);
    if (delta > 0) {
        ++waitingForRoom_[workerId];
    } else if (auto it = waitingForRoom_.find(workerId);
               it != waitingForRoom_.end() && --it->second == 0) {
        waitingForRoom_.erase(it);
    }
}

void Fleet::polling(const std::string& workerId, int delta) {
    Guard g(mu_);
    if (Worker* w = workers_.find(workerId)) {
        if (delta > 0)
            ++w->polling;
        else if (w->polling > 0)
            --w->polling;
        workers_.touch(workerId);
    }
}

}  // namespace tessera::coord
