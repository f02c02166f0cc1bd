// The state folder beyond the running jobs: ended jobs beyond the retention policy go with
// their files, blobs no job references and none holds are collected, and at start what no
// job owns is swept; the blob index in the store.
#pragma once

#include <filesystem>
#include <mutex>
#include <set>
#include <vector>

#include "farm_state.h"
#include "fleet.h"
#include "job.h"
#include "job_events.h"
#include "tessera/digest.h"

namespace tessera::coord {

class StateFolder {
public:
    StateFolder(FarmState& s, Fleet& fleet, JobEvents& events)
        : s_(s), fleet_(fleet), events_(events) {}

    // With s.mu held. Removes the ended jobs beyond retention (its files without the lock).
    void applyRetention(std::unique_lock<std::mutex>& lk);
    // At start: results and journal folders of jobs the coordinator does not know.
    void sweep();
    // A client was told the blob is here: garbage collection spares it for a while.
    void holdBlob(const Digest& d);
    // Whether workers may fetch blob `d`: not if it is a job's reference (which only the
    // coordinator reads) and no job's scene file.
    bool workersMayFetch(const Digest& d) const;
    // The blob index in the store (once a blob is on disk); needs no lock.
    void blobStored(const Digest& d);

private:
    // What a job has in the state folder.
    void jobFiles(const Job& j, std::vector<std::filesystem::path>* out) const;
    // Removes the final merge states (final.bin) of done jobs past RetentionPolicy's
    // extendSeconds, and oldest first while the ended jobs' bytes are beyond maxBytes, before
    // retention weighs whole jobs; their figures in *ended drop accordingly.
    void dropFinalStates(std::vector<EndedJob>* ended);
    // Deletes the blobs among `candidates` that no job references and none holds; returns
    // how many.
    size_t collectBlobs(const std::set<std::string>& candidates);

    FarmState& s_;
    Fleet& fleet_;
    JobEvents& events_;
    EndedJobBytes endedBytes_;  // what each ended job keeps, for the byte limit
};

}  // namespace tessera::coord
