// The durable record of a running job's merges: an append-only journal of the tiles as the
// workers sent them, and a checkpoint of the accumulation buffer together with the set of
// units it holds. A unit is acknowledged to its worker only once its journal record is on
// disk, so after a crash
//     checkpoint  +  every journal record of a unit the checkpoint lacks
// is exactly the set of acknowledged merges: none lost, none merged twice.
//
// Files in the job's folder: checkpoint.bin (written to a temporary file, fsynced, renamed),
// journal-<generation>.bin. A checkpoint starts a new journal generation that carries over
// the records of units still in flight (appended but not yet merged), so the older journals
// can be deleted once the checkpoint is durable. Replaying tolerates a torn last record
// (a crash mid-append: that unit was never acknowledged).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace tessera::coord {

class Journal {
public:
    // Opens a new generation after the highest one present in `dir` (created if needed).
    explicit Journal(std::filesystem::path dir, bool fsync = true);
    ~Journal();

    // Appends one record (written, not yet synced). Not thread-safe against rotate(): the
    // coordinator calls both under its lock.
    void append(uint32_t unit, const std::string& tileExr);
    // Makes every record appended so far durable. Thread-safe, and cheap to call from
    // several threads at once (one fsync covers them all).
    void sync();

    // Starts a new generation holding copies of `carry` (records still needed after the
    // checkpoint being taken) and returns the files the checkpoint makes obsolete.
    std::vector<std::filesystem::path> rotate(
        const std::vector<std::pair<uint32_t, const std::string*>>& carry);
    // The new generation's copies on disk, then the obsolete files deleted: call after the
    // checkpoint that rotate() prepared for has been renamed into place.
    void retire(const std::vector<std::filesystem::path>& obsolete);

    uint64_t bytesSinceRotate() const { return bytes_; }

    // Every record of every journal in `dir`, oldest generation first. Returns the number of
    // torn or corrupt tails skipped.
    static size_t replay(const std::filesystem::path& dir,
                         const std::function<void(uint32_t unit, std::string tileExr)>& fn);

    // The checkpoint: `bytes` replace checkpoint.bin atomically (tmp, fsync, rename, fsync dir).
    static void writeCheckpoint(const std::filesystem::path& dir, const std::string& bytes,
                                bool fsync = true);
    // Empty when there is none.
    static std::string readCheckpoint(const std::filesystem::path& dir);

private:
    struct File;
    std::shared_ptr<File> open(uint64_t generation);

    std::filesystem::path dir_;
    bool fsync_;
    uint64_t generation_ = 0, bytes_ = 0;
    std::mutex fileMu_;  // guards cur_ against rotate() while sync() reads it
    std::shared_ptr<File> cur_;
};

}  // namespace tessera::coord
