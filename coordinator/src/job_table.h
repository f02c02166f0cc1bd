// Every job this coordinator knows, by id: what the scheduler ranks for a worker's next unit,
// what the submission limits count, the blocklists and the listing in submission order. Not
// thread-safe: the coordinator's lock covers it.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "job.h"

namespace tessera::coord {

class JobTable {
public:
    using Map = std::map<std::string, std::unique_ptr<Job>>;

    Job* find(const std::string& id);
    const Job* find(const std::string& id) const;
    // Adds (or replaces) the job under its record's id.
    Job& add(std::unique_ptr<Job> job);
    void erase(const std::string& id) { jobs_.erase(id); }
    size_t size() const { return jobs_.size(); }
    const Map& all() const { return jobs_; }
    Map& all() { return jobs_; }

    // Submission order: the next job's, and one a recovered job already has.
    uint64_t nextOrder() { return nextOrder_++; }
    void sawOrder(uint64_t order) { nextOrder_ = std::max(nextOrder_, order + 1); }

    // Merge buffers that the queued and running jobs hold (jobMemoryBytes each).
    uint64_t memoryReserved() const;
    // Queued or running jobs of one client.
    uint32_t activeOf(const std::string& client) const;
    // The job a worker's next unit comes from (ranksBefore), among the jobs that are not over,
    // have a unit waiting and have not blocklisted it (`blocklistAfter` failed units); null:
    // none it may take.
    Job* pickFor(const std::string& workerId, int blocklistAfter);
    // Worker id -> ids of the jobs it is blocklisted from.
    std::map<std::string, std::vector<std::string>> blocklists(int blocklistAfter) const;
    // Up to `n` jobs submitted after `order`, in submission order; *more: whether others follow.
    std::vector<const Job*> page(uint64_t afterOrder, size_t n, bool* more) const;

private:
    Map jobs_;
    uint64_t nextOrder_ = 1;
};

}  // namespace tessera::coord
