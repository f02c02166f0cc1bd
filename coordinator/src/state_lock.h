// One coordinator per state folder: an exclusive flock(2) on STATE/lock, held for the
// process's life. Two coordinators on one folder would each keep their own view of the
// jobs in memory and overwrite each other's records.
#pragma once

#include <filesystem>
#include <string>

namespace tessera::coord {

class StateLock {
public:
    // Takes the lock; throws tessera::Error naming the holder when another process has it.
    explicit StateLock(const std::filesystem::path& stateDir);
    ~StateLock();
    StateLock(const StateLock&) = delete;
    StateLock& operator=(const StateLock&) = delete;

    // Writes who holds the lock (pid, host, `what`, start time) into the file, for the
    // message a second coordinator gives.
    void describe(const std::string& what);
    const std::filesystem::path& path() const { return path_; }

private:
    std::filesystem::path path_;
    int fd_ = -1;
};

}  // namespace tessera::coord
