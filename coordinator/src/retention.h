// Retention of ended jobs (done, failed, cancelled): which of them a coordinator forgets,
// and which blobs it may then delete. A job beyond retention goes from memory, from the
// database and from the state folder (results, convergence log, journal folder), and so do
// the blobs that no job left references. StateFolder (state_folder.h) applies this every
// half second and at start, to what it recovered.
#pragma once

#include <grpcpp/support/status.h>

#include <chrono>
#include <cstdint>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "tessera/v1/client.pb.h"

namespace tessera::coord {

struct RetentionPolicy {
    // At most this many ended jobs are kept, those that ended last (0: no limit).
    uint32_t maxJobs = 1000;
    // An ended job is kept this long after it ended (0: no limit).
    double maxSeconds = 7 * 86400.0;
    bool limited() const { return maxJobs > 0 || maxSeconds > 0; }
};

struct EndedJob {
    std::string id;
    double endedUnix = 0;
    uint64_t seq = 0;  // submission order: ties of endedUnix keep the later job
};

// The ended jobs beyond `p` at `nowUnix`: every one that ended more than maxSeconds ago, and
// all but the maxJobs that ended last. In no particular order.
std::vector<std::string> beyondRetention(std::vector<EndedJob> ended, const RetentionPolicy& p,
                                         double nowUnix);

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
