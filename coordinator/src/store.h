// Where the coordinator keeps what must outlive a request. Today the records live in memory
// (blobs are already files under --state); the interface is what a persistent store (SQLite,
// issue 7) implements, so the scheduler does not change when it arrives.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "tessera/v1/client.pb.h"

namespace tessera::coord {

// The durable part of a job: what was asked and how far it got. Units, leases and the
// accumulation buffer are rebuilt or checkpointed separately.
struct JobRecord {
    std::string id;
    v1::JobSpec spec;
    v1::JobState state = v1::JOB_STATE_QUEUED;
    std::string error;
    double submittedUnix = 0, startedUnix = 0, finishedUnix = 0;
    std::string resultExr, resultPng;  // paths of the final image, once done
};

struct WorkerRecord {
    std::string id, name, version;
    int threads = 0;
    uint64_t memoryBytes = 0;
};

class StateStore {
public:
    virtual ~StateStore() = default;
    virtual void saveJob(const JobRecord& job) = 0;
    virtual void saveWorker(const WorkerRecord& worker) = 0;
    // Everything saved so far (for a restart).
    virtual std::vector<JobRecord> loadJobs() = 0;
    virtual std::vector<WorkerRecord> loadWorkers() = 0;
};

// Records in memory only: a restart forgets the jobs (the blobs stay on disk).
class MemoryStateStore : public StateStore {
public:
    void saveJob(const JobRecord& job) override {
        std::lock_guard<std::mutex> g(mu_);
        jobs_[job.id] = job;
    }
    void saveWorker(const WorkerRecord& w) override {
        std::lock_guard<std::mutex> g(mu_);
        workers_[w.id] = w;
    }
    std::vector<JobRecord> loadJobs() override {
        std::lock_guard<std::mutex> g(mu_);
        std::vector<JobRecord> v;
        for (auto& [k, j] : jobs_) v.push_back(j);
        return v;
    }
    std::vector<WorkerRecord> loadWorkers() override {
        std::lock_guard<std::mutex> g(mu_);
        std::vector<WorkerRecord> v;
        for (auto& [k, w] : workers_) v.push_back(w);
        return v;
    }

private:
    std::mutex mu_;
    std::map<std::string, JobRecord> jobs_;
    std::map<std::string, WorkerRecord> workers_;
};

}  // namespace tessera::coord
