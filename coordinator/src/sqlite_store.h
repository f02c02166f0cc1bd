// The coordinator's records in SQLite (WAL mode) at <state>/tessera.db. Each save is one
// transaction; with WAL and synchronous=NORMAL a commit survives a crash of the process
// (kill -9), and the last ones before a power loss may be lost — the merges themselves are
// fsynced in the journals, so a lost record only costs a re-render of unacknowledged units.
#pragma once

#include <filesystem>
#include <mutex>

#include "store.h"

struct sqlite3;

namespace tessera::coord {

class SqliteStateStore : public StateStore {
public:
    // Opens (creating or migrating) the database; throws tessera::Error naming the file.
    explicit SqliteStateStore(const std::filesystem::path& file);
    ~SqliteStateStore() override;

    void saveJob(const JobRecord& job) override;
    void saveJobSpec(const std::string& jobId, const v1::JobSpec& spec) override;
    void saveJobHistory(const std::string& jobId, const std::string& history) override;
    void saveUnitAttempts(const std::string& jobId, uint32_t unit, int attempts) override;
    void saveUnitFailures(const std::string& jobId, uint32_t unit,
                          const std::string& failures) override;
    void saveWorker(const WorkerRecord& worker) override;
    void saveBlob(const Digest& d, double storedUnix) override;
    void deleteJob(const std::string& jobId) override;
    void deleteBlob(const std::string& sha256) override;
    std::vector<JobRecord> loadJobs() override;
    std::map<uint32_t, int> loadUnitAttempts(const std::string& jobId) override;
    std::map<uint32_t, std::string> loadUnitFailures(const std::string& jobId) override;
    std::vector<WorkerRecord> loadWorkers() override;
    uint64_t blobCount() override;

private:
    // `exclusive`: the WAL index in this process's memory instead of a shared file.
    void open(bool exclusive);
    void exec(const char* sql);
    std::filesystem::path file_;
    std::mutex mu_;
    sqlite3* db_ = nullptr;
};

}  // namespace tessera::coord
