// Where the coordinator keeps what must outlive it: job records (spec, state, counters), unit
// failure counts, workers and the blob index. The embedded default is SQLite under --state
// (sqlite_store.h); MemoryStateStore keeps everything in memory for tests and benchmarks.
// The accumulation buffers are not here: each running job's checkpoint and journal live in
// files beside the database (journal.h), written far more often than these records.
#pragma once

#include <algorithm>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "tessera/digest.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

struct JobRecord {
    std::string id;
    uint64_t seq = 0;    // submission order
    std::string client;  // who submitted it (a token's fingerprint), for per-client limits
    v1::JobSpec spec;
    v1::JobState state = v1::JOB_STATE_QUEUED;
    std::string error;
    double submittedUnix = 0, startedUnix = 0, finishedUnix = 0;
    double renderSeconds = 0;          // as of the last save while running; final once done
    std::string resultExr, resultPng;  // paths of the final image, once done
    uint32_t duplicates = 0, failedAttempts = 0;
    std::map<std::string, int> workerFailures;  // for the blocklist
    // Kept for finished jobs, whose buffers are gone.
    uint64_t invalidSamples = 0, samplesTotal = 0;
    double errorEstimate = -1;
    v1::EstimateReliability estimateReliability = v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES;
    // As loaded only: the job's unit history (job_history.h), saved with saveJobHistory.
    std::string history;
};

struct WorkerRecord {
    std::string id, name, version;
    int threads = 0;
    uint64_t memoryBytes = 0;
    double lastSeenUnix = 0;
};

class StateStore {
public:
    virtual ~StateStore() = default;
    // The record's fields that change while a job lives; its spec (which does not, but for
    // the priority, kept apart) only when the job is new. `history` is not saved here.
    virtual void saveJob(const JobRecord& job) = 0;
    // The job's unit history (job_history.h): what its units show once its buffers are gone.
    // The spec of a job saved already, again (saveJob writes it only with a new job): an
    // extension changes it.
    virtual void saveJobSpec(const std::string& jobId, const v1::JobSpec& spec) = 0;
    virtual void saveJobHistory(const std::string& jobId, const std::string& history) = 0;
    // A unit's failed attempts; setting 0 forgets its failures too (a retried job).
    virtual void saveUnitAttempts(const std::string& jobId, uint32_t unit, int attempts) = 0;
    // A unit's latest failed attempts, as encoded by the caller.
    virtual void saveUnitFailures(const std::string& jobId, uint32_t unit,
                                  const std::string& failures) = 0;
    virtual void saveWorker(const WorkerRecord& worker) = 0;
    virtual void saveBlob(const Digest& d, double storedUnix) = 0;
    // Forgets a job and its unit attempts.
    virtual void deleteJob(const std::string& jobId) = 0;
    // Forgets a blob of the index (its file was deleted).
    virtual void deleteBlob(const std::string& sha256) = 0;
    // Everything saved so far (for a restart), jobs in submission order.
    virtual std::vector<JobRecord> loadJobs() = 0;
    virtual std::map<uint32_t, int> loadUnitAttempts(const std::string& jobId) = 0;
    virtual std::map<uint32_t, std::string> loadUnitFailures(const std::string& jobId) = 0;
    virtual std::vector<WorkerRecord> loadWorkers() = 0;
    virtual uint64_t blobCount() = 0;
};

// Records in memory only: a restart forgets the jobs (the blobs stay on disk).
class MemoryStateStore : public StateStore {
public:
    void saveJob(const JobRecord& job) override {
        std::lock_guard<std::mutex> g(mu_);
        std::string history = std::move(jobs_[job.id].history);
        jobs_[job.id] = job;
        jobs_[job.id].history = std::move(history);
    }
    void saveJobSpec(const std::string& jobId, const v1::JobSpec& spec) override {
        std::lock_guard<std::mutex> g(mu_);
        if (auto it = jobs_.find(jobId); it != jobs_.end()) it->second.spec = spec;
    }
    void saveJobHistory(const std::string& jobId, const std::string& history) override {
        std::lock_guard<std::mutex> g(mu_);
        if (auto it = jobs_.find(jobId); it != jobs_.end()) it->second.history = history;
    }
    void saveUnitAttempts(const std::string& jobId, uint32_t unit, int attempts) override {
        std::lock_guard<std::mutex> g(mu_);
        attempts_[jobId][unit] = attempts;
        if (attempts == 0) failures_[jobId].erase(unit);
    }
    void saveUnitFailures(const std::string& jobId, uint32_t unit,
                          const std::string& failures) override {
        std::lock_guard<std::mutex> g(mu_);
        failures_[jobId][unit] = failures;
    }
    void saveWorker(const WorkerRecord& w) override {
        std::lock_guard<std::mutex> g(mu_);
        workers_[w.id] = w;
    }
    void saveBlob(const Digest& d, double) override {
        std::lock_guard<std::mutex> g(mu_);
        blobs_[d.sha256] = d.size;
    }
    void deleteJob(const std::string& jobId) override {
        std::lock_guard<std::mutex> g(mu_);
        jobs_.erase(jobId);
        attempts_.erase(jobId);
        failures_.erase(jobId);
    }
    void deleteBlob(const std::string& sha256) override {
        std::lock_guard<std::mutex> g(mu_);
        blobs_.erase(sha256);
    }
    std::vector<JobRecord> loadJobs() override {
        std::lock_guard<std::mutex> g(mu_);
        std::vector<JobRecord> v;
        for (auto& [k, j] : jobs_) v.push_back(j);
        std::sort(v.begin(), v.end(), [](auto& a, auto& b) { return a.seq < b.seq; });
        return v;
    }
    std::map<uint32_t, int> loadUnitAttempts(const std::string& jobId) override {
        std::lock_guard<std::mutex> g(mu_);
        return attempts_[jobId];
    }
    std::map<uint32_t, std::string> loadUnitFailures(const std::string& jobId) override {
        std::lock_guard<std::mutex> g(mu_);
        return failures_[jobId];
    }
    std::vector<WorkerRecord> loadWorkers() override {
        std::lock_guard<std::mutex> g(mu_);
        std::vector<WorkerRecord> v;
        for (auto& [k, w] : workers_) v.push_back(w);
        return v;
    }
    uint64_t blobCount() override {
        std::lock_guard<std::mutex> g(mu_);
        return blobs_.size();
    }

private:
    std::mutex mu_;
    std::map<std::string, JobRecord> jobs_;
    std::map<std::string, std::map<uint32_t, int>> attempts_;
    std::map<std::string, std::map<uint32_t, std::string>> failures_;
    std::map<std::string, WorkerRecord> workers_;
    std::map<std::string, uint64_t> blobs_;
};

}  // namespace tessera::coord
