// Retention of ended jobs (done, failed, cancelled): which of them a coordinator forgets,
// and which blobs it may then delete. A job beyond retention goes from memory, from the
// database and from the state folder (results, convergence log, journal folder), and so do
// the blobs that no job left references. StateFolder (state_folder.h) applies this every
// half second and at start, to what it recovered.
#pragma once

#include <grpcpp/support/status.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "store.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

struct RetentionPolicy {
    // At most this many ended jobs are kept, those that ended last (0: no limit).
    uint32_t maxJobs = 1000;
    // An ended job is kept this long after it ended (0: no limit).
    double maxSeconds = 7 * 86400.0;
    // The ended jobs that ended last are kept while the bytes they keep together (records,
    // specs, unit histories, results and logs: endedJobBytes) stay within this; the latest is
    // kept whatever its size, so that its result can be fetched (0: no limit).
    uint64_t maxBytes = uint64_t(8) << 30;
    // A done job keeps its final merge state (final.bin, from which `tessera extend` goes on,
    // about as large as its merge buffers) this long after it ended (0: none is kept, done
    // jobs cannot be extended), and only while the ended jobs' bytes are within maxBytes:
    // those states go first, oldest first, before any whole job does.
    double extendSeconds = 86400.0;
    bool limited() const {
        return maxJobs > 0 || maxSeconds > 0 || maxBytes > 0 || extendSeconds > 0;
    }
};

struct EndedJob {
    std::string id;
    double endedUnix = 0;
    uint64_t seq = 0;    // submission order: ties of endedUnix keep the later job
    uint64_t bytes = 0;  // endedJobBytes
};

// The ended jobs beyond `p` at `nowUnix`: every one that ended more than maxSeconds ago, all
// but the maxJobs that ended last, and all but the latest ones whose bytes fit in maxBytes.
// In no particular order.
std::vector<std::string> beyondRetention(std::vector<EndedJob> ended, const RetentionPolicy& p,
                                         double nowUnix);
// True when no job of `ended` can be beyond `p`, whatever the time (a shortcut for the
// periodic pass: no age limit, and within the count and byte limits).
bool withinRetention(const std::vector<EndedJob>& ended, const RetentionPolicy& p);

// What an ended job keeps: its record in the database (the spec, its texts, and a unit
// history of `units` units) and those of `files` that exist (a folder with what it holds).
uint64_t endedJobBytes(const JobRecord& rec, size_t units,
                       const std::vector<std::filesystem::path>& files);

// endedJobBytes of each ended job, measured once and then remembered: its files are not
// written again once it ended and nothing writes them any more (`settled`). Measured again
// when it ended anew (a retried job), forgotten once it is gone.
class EndedJobBytes {
public:
    uint64_t of(const std::string& id, double endedUnix, bool settled,
                const std::function<uint64_t()>& measure);
    // Forgets the jobs not asked for since the last prune (removed, or running again).
    void prune();
    // Forgets one job's figure (its files changed), measured again when next asked for.
    void forget(const std::string& id) { known_.erase(id); }

private:
    struct Entry {
        double endedUnix = 0;
        uint64_t bytes = 0;
        bool seen = false;
    };
    std::unordered_map<std::string, Entry> known_;
};

// Adds the SHA-256 of every blob the spec names (scene, its files, the reference) to *out:
// blob files are named by it.
void blobsOf(const v1::JobSpec& spec, std::set<std::string>* out);

// The job a file under results/ belongs to ("JOB.exr", "JOB.partial.exr",
// "JOB.convergence.csv.tmp" -> "JOB"); job ids hold no dot.
std::string_view jobOfResultFile(std::string_view fileName);

// NOT_FOUND for a job the coordinator does not know, saying why it may be gone.
grpc::Status unknownJob(const std::string& id);

// Blobs garbage collection must spare: those a client was just told the coordinator has
// (FindMissingBlobs), for `grace`, so that a client between its question and its SubmitJob
// does not lose a blob it then does not upload; and those a submission being checked names
// (pinned until it is recorded or refused).
class BlobHolds {
public:
    using Clock = std::chrono::steady_clock;
    explicit BlobHolds(std::chrono::seconds grace = std::chrono::minutes(10)) : grace_(grace) {}
    void hold(const std::string& sha256, Clock::time_point now = Clock::now());
    void pin(const std::string& sha256) { ++pins_[sha256]; }
    void unpin(const std::string& sha256);
    bool held(const std::string& sha256, Clock::time_point now = Clock::now()) const;
    // Forgets the holds that ran out; the map stays as small as a grace period's questions.
    void prune(Clock::time_point now = Clock::now());
    size_t size() const { return until_.size() + pins_.size(); }

private:
    std::chrono::seconds grace_;
    std::unordered_map<std::string, Clock::time_point> until_;
    std::unordered_map<std::string, uint32_t> pins_;
};

// Pins the blobs a spec names for as long as it lives (a submission being checked). Made
// and destroyed under the lock that guards `holds`.
class BlobPins {
public:
    BlobPins(BlobHolds& holds, const v1::JobSpec& spec);
    ~BlobPins();
    BlobPins(const BlobPins&) = delete;
    BlobPins& operator=(const BlobPins&) = delete;

private:
    BlobHolds& holds_;
    std::set<std::string> named_;
};

}  // namespace tessera::coord
