// What the state folder holds beyond the running jobs (state_folder.h): ended jobs removed
// beyond retention with their files, blobs no job needs collected, what no job owns swept.
#include "state_folder.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <unordered_set>

#include "tessera/digest.h"
#include "unit_logs.h"

namespace tessera::coord {

namespace fs = std::filesystem;

void StateFolder::blobStored(const Digest& d) {
    try {
        s_.store->saveBlob(d, farm::nowUnix());
    } catch (const std::exception& e) {
        s_.storage.failed("saving blob " + d.str(), e.what());
    }
}

bool StateFolder::workersMayFetch(const Digest& d) const {
    bool reference = false;
    for (const auto& [id, j] : s_.jobs.all())
        if (j->rec.spec.has_reference() && farm::fromProto(j->rec.spec.reference()) == d)
            reference = true;
    if (!reference) return true;
    for (const auto& [id, j] : s_.jobs.all()) {
        const v1::SceneManifest& m = j->rec.spec.manifest();
        if (farm::fromProto(m.scene().digest()) == d) return true;
        for (const v1::SceneFile& f : m.files())
            if (farm::fromProto(f.digest()) == d) return true;
    }
    return false;
}

void StateFolder::holdBlob(const Digest& d) { s_.blobHolds.hold(d.sha256); }

void StateFolder::jobFiles(const Job& j, std::vector<fs::path>* out) const {
    const std::string& id = j.rec.id;
    out->push_back(s_.jobDir(id));
    for (const std::string& f : {j.rec.resultExr, j.rec.resultPng})
        if (!f.empty()) out->emplace_back(f);
    out->push_back(s_.resultsDir / (id + ".exr"));
    out->push_back(s_.resultsDir / (id + ".png"));
    out->push_back(s_.resultsDir / (id + ".partial.exr"));
    out->push_back(s_.logPath(id));
    out->push_back(s_.logPath(id).string() + ".tmp");
    out->push_back(UnitLogs::pathOf(s_.resultsDir, id));
    out->push_back(UnitLogs::pathOf(s_.resultsDir, id).string() + ".tmp");
}

size_t StateFolder::collectBlobs(const std::set<std::string>& candidates) {
    std::set<std::string> used;
    for (const auto& [id, j] : s_.jobs.all()) blobsOf(j->rec.spec, &used);
    const auto now = Clock::now();
    size_t removed = 0;
    for (const std::string& sha : candidates) {
        if (used.count(sha) || s_.blobHolds.held(sha, now) || !isValidSha256Hex(sha)) continue;
        // Under the lock, so that a FindMissingBlobs or SubmitJob either holds the blob before
        // this looks or finds it gone (and uploads it again).
        std::error_code ec;
        if (!fs::remove(s_.blobs.dir() / sha, ec)) continue;
        ++removed;
        try {
            s_.store->deleteBlob(sha);
        } catch (const std::exception& e) {
            s_.storage.failed("removing blob " + sha + " from the index", e.what());
        }
    }
    return removed;
}

void StateFolder::dropFinalStates(std::vector<EndedJob>* ended) {
    const RetentionPolicy& p = s_.opts.retention;
    struct Final {
        size_t index;
        fs::path path;
        uint64_t bytes;
    };
    std::vector<Final> finals;
    uint64_t total = 0;
    for (size_t i = 0; i < ended->size(); ++i) {
        total += (*ended)[i].bytes;
        const Job* j = s_.jobs.find((*ended)[i].id);
        if (!j || j->rec.state != v1::JOB_STATE_DONE || j->writingResult) continue;
        std::error_code ec;
        const fs::path f = s_.jobDir(j->rec.id) / "final.bin";
        const uintmax_t bytes = fs::file_size(f, ec);
        if (!ec) finals.push_back({i, f, uint64_t(bytes)});
    }
    std::sort(finals.begin(), finals.end(), [&](const Final& a, const Final& b) {
        return (*ended)[a.index].endedUnix < (*ended)[b.index].endedUnix;
    });
    const double now = farm::nowUnix();
    for (const Final& f : finals) {
        EndedJob& e = (*ended)[f.index];
        const bool expired = p.extendSeconds > 0 && now - e.endedUnix > p.extendSeconds;
        const bool over = p.maxBytes > 0 && total > p.maxBytes;
        if (!expired && !over) continue;
        // One unlink, under the lock: an extension that starts now finds it gone and says so.
        std::error_code ec;
        if (!fs::remove(f.path, ec)) continue;
        spdlog::info("job={} event=final-state-dropped bytes={} reason={}", e.id, f.bytes,
                     expired ? "extend-seconds" : "max-ended-bytes");
        total -= std::min(total, f.bytes);
        e.bytes -= std::min(e.bytes, f.bytes);
        endedBytes_.forget(e.id);
    }
}

void StateFolder::applyRetention(std::unique_lock<std::mutex>& lk) {
    std::vector<fs::path> files;
    size_t removed = 0, blobs = 0;
    {
        s_.blobHolds.prune();
        if (!s_.opts.retention.limited()) return;
        std::vector<EndedJob> ended;
        for (const auto& [id, j] : s_.jobs.all())
            if (farm::isTerminal(j->rec.state)) {
                const uint64_t bytes = endedBytes_.of(
                    // The job by name: clang before 16 cannot capture a structured binding.
                    id, j->rec.finishedUnix, !j->partialPending && !j->writingResult,
                    [&, &job = *j] {
                        std::vector<fs::path> own;
                        jobFiles(job, &own);
                        return endedJobBytes(job.rec, job.units.size(), own);
                    });
                ended.push_back({id, j->rec.finishedUnix, j->order, bytes});
            }
        endedBytes_.prune();
        dropFinalStates(&ended);
        if (withinRetention(ended, s_.opts.retention)) return;
        std::set<std::string> candidates;
        std::unordered_set<std::string> removedIds;
        for (const std::string& id :
             beyondRetention(std::move(ended), s_.opts.retention, farm::nowUnix())) {
            Job* j = s_.jobs.find(id);
            // A result being synced, a checkpoint or a partial image being written hold the
            // job without the lock: it goes at a later pass.
            if (!j || *j->syncing > 0 || j->checkpointing || j->partialPending || j->writingResult)
                continue;
            try {
                s_.store->deleteJob(id);
            } catch (const std::exception& e) {
                s_.storage.failed("removing job " + id, e.what());
                break;  // kept whole, in memory and on disk, until the database takes writes
            }
            jobFiles(*j, &files);
            blobsOf(j->rec.spec, &candidates);
            spdlog::debug("job={} event=retired state={}", id, farm::stateName(j->rec.state));
            s_.jobs.erase(id);
            removedIds.insert(id);
            ++removed;
        }
        if (removed == 0) return;
        fleet_.forgetJobs(removedIds);
        s_.jobsRetired += removed;
        // Watchers of a removed job wake up and find it gone.
        for (const std::string& id : removedIds) events_.erase(id);
        blobs = collectBlobs(candidates);
    }
    lk.unlock();
    for (const fs::path& f : files) {
        std::error_code ec;
        fs::remove_all(f, ec);
    }
    lk.lock();
    spdlog::info(
        "event=retention removed_jobs={} removed_blobs={} retain_jobs={} "
        "retain_seconds={} max_ended_bytes={}",
        removed, blobs, s_.opts.retention.maxJobs, s_.opts.retention.maxSeconds,
        s_.opts.retention.maxBytes);
}

void StateFolder::sweep() {
    std::error_code ec;
    size_t files = 0;
    // What a crash between a job's removal and its files' left, or files of jobs whose
    // records are gone: results and journal folders of jobs the coordinator does not know.
    for (auto& e : fs::directory_iterator(s_.resultsDir, ec)) {
        if (s_.jobs.find(std::string(jobOfResultFile(e.path().filename().string())))) continue;
        std::error_code rec;
        files += fs::remove_all(e.path(), rec) > 0;
    }
    for (auto& e : fs::directory_iterator(s_.jobsDir, ec)) {
        const Job* j = s_.jobs.find(e.path().filename().string());
        if (j && !farm::isTerminal(j->rec.state)) continue;
        std::error_code rec;
        // A done job keeps its final merge state (final.bin), from which an extension goes
        // on; the rest of its folder goes.
        if (j && j->rec.state == v1::JOB_STATE_DONE && fs::exists(e.path() / "final.bin", rec)) {
            for (auto& f : fs::directory_iterator(e.path(), rec))
                if (f.path().filename() != "final.bin") files += fs::remove_all(f.path(), rec) > 0;
            continue;
        }
        files += fs::remove_all(e.path(), rec) > 0;
    }
    // Blobs no job references. No client can be between its questions and its submission
    // while the coordinator starts: none is held.
    std::set<std::string> candidates;
    for (auto& e : fs::directory_iterator(s_.blobs.dir(), ec))
        if (e.is_regular_file()) candidates.insert(e.path().filename().string());
    const size_t blobs = collectBlobs(candidates);
    if (files + blobs > 0)
        spdlog::info("event=state-swept removed_files={} removed_blobs={}", files, blobs);
}

}  // namespace tessera::coord
