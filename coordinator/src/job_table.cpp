#include "job_table.h"

#include <algorithm>

#include "scheduling.h"
#include "tessera/farm/common.h"

namespace tessera::coord {

Job* JobTable::find(const std::string& id) {
    auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second.get();
}

const Job* JobTable::find(const std::string& id) const {
    auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second.get();
}

Job& JobTable::add(std::unique_ptr<Job> job) {
    Job& j = *job;
    jobs_[j.rec.id] = std::move(job);
    return j;
}

uint64_t JobTable::memoryReserved() const {
    uint64_t n = 0;
    for (const auto& [id, j] : jobs_)
        if (!farm::isTerminal(j->rec.state)) n += j->memoryBytes;
    return n;
}

uint32_t JobTable::activeOf(const std::string& client) const {
    uint32_t n = 0;
    for (const auto& [id, j] : jobs_)
        n += j->rec.client == client && !farm::isTerminal(j->rec.state);
    return n;
}

Job* JobTable::pickFor(const std::string& workerId, int blocklistAfter) {
    Job* best = nullptr;
    for (auto& [id, jp] : jobs_) {
        Job& j = *jp;
        if (farm::isTerminal(j.rec.state) || !j.hasPendingUnit()) continue;
        auto f = j.rec.workerFailures.find(workerId);
        if (f != j.rec.workerFailures.end() && f->second >= blocklistAfter) continue;
        if (!best || ranksBefore({j.rec.spec.priority(), j.served, j.order},
                                 {best->rec.spec.priority(), best->served, best->order}))
            best = &j;
    }
    return best;
}

std::map<std::string, std::vector<std::string>> JobTable::blocklists(int blocklistAfter) const {
    std::map<std::string, std::vector<std::string>> out;
    for (const auto& [id, j] : jobs_)
        for (const auto& [worker, failures] : j->rec.workerFailures)
            if (failures >= blocklistAfter) out[worker].push_back(id);
    return out;
}

std::vector<const Job*> JobTable::page(uint64_t afterOrder, size_t n, bool* more) const {
    std::vector<const Job*> v;
    for (const auto& [id, j] : jobs_)
        if (j->order > afterOrder) v.push_back(j.get());
    std::sort(v.begin(), v.end(), [](const Job* a, const Job* b) { return a->order < b->order; });
    if (more) *more = v.size() > n;
    if (v.size() > n) v.resize(n);
    return v;
}

}  // namespace tessera::coord
