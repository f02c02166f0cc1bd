// The units' logs: what a worker logged while rendering each attempt of a unit (sent with its
// result or failure), kept in the state folder as results/JOB.unitlog for as long as the job
// is kept (retention and `tessera delete` remove it with the job's other files; a restart
// reads it again). Bounded per attempt (cut, made valid UTF-8), per unit (its latest
// attempts) and per job (the oldest entries go first). Appends are not synced: a crash of the
// machine may lose the latest lines, never the merged image, and a torn last entry is ignored.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace tessera::coord {

// What one attempt's log may hold (UTF-8 bytes); a longer one is cut on a character boundary.
inline constexpr size_t kMaxUnitLogBytes = 16 * 1024;
// Attempts of one unit whose logs are kept (the latest).
inline constexpr size_t kMaxUnitLogAttempts = 8;
// What a job's unit logs may take on disk, by default: beyond it the oldest entries go.
inline constexpr uint64_t kMaxJobUnitLogBytes = uint64_t(32) << 20;

struct UnitLogEntry {
    uint32_t unit = 0;
    uint32_t attempt = 0;  // the unit's attempt in its job's run, 1 for the first
    bool failed = false;
    bool cut = false;  // cut to kMaxUnitLogBytes
    double timeUnix = 0;
    std::string worker;  // its name
    std::string text;
};

class UnitLogs {
public:
    explicit UnitLogs(std::filesystem::path resultsDir, uint64_t maxJobBytes = kMaxJobUnitLogBytes);

    static std::filesystem::path pathOf(const std::filesystem::path& resultsDir,
                                        const std::string& jobId) {
        return resultsDir / (jobId + ".unitlog");
    }
    // Entries of `jobId` to append; their text is cut and repaired here.
    void record(const std::string& jobId, std::vector<UnitLogEntry> entries);
    // The unit's kept entries, oldest first.
    std::vector<UnitLogEntry> read(const std::string& jobId, uint32_t unit) const;
    // Every kept entry of the job, oldest first.
    std::vector<UnitLogEntry> readAll(const std::string& jobId) const;
    // Forgets the job's logs (its file).
    void remove(const std::string& jobId);

    // `text` as an entry keeps it: valid UTF-8, at most kMaxUnitLogBytes; *cut says whether it
    // had to be cut.
    static std::string bounded(std::string_view text, bool* cut);

private:
    // Rewrites the job's file with its newest entries, within three quarters of the bound.
    void compact(const std::string& jobId);

    std::filesystem::path dir_;
    uint64_t maxJobBytes_;
    mutable std::mutex mu_;  // appends, reads and rewrites of the files
};

}  // namespace tessera::coord
