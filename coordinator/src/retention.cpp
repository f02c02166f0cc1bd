// Retention of ended jobs and the state folder's garbage collection (retention.h): the
// policy's pure parts, and the Coordinator's passes that apply it while it runs and at start.
#include "retention.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <unordered_set>

#include "coordinator.h"
#include "tessera/digest.h"

namespace tessera::coord {

namespace fs = std::filesystem;

std::vector<std::string> beyondRetention(std::vector<EndedJob> ended, const RetentionPolicy& p,
                                         double nowUnix) {
    std::vector<std::string> out;
    // Latest ended first: the first maxJobs are the ones a count limit keeps.
    std::sort(ended.begin(), ended.end(), [](const EndedJob& a, const EndedJob& b) {
        return a.endedUnix != b.endedUnix ? a.endedUnix > b.endedUnix : a.seq > b.seq;
    });
    for (size_t i = 0; i < ended.size(); ++i) {
        const bool tooMany = p.maxJobs > 0 && i >= p.maxJobs;
        const bool tooOld = p.maxSeconds > 0 && nowUnix - ended[i].endedUnix > p.maxSeconds;
        if (tooMany || tooOld) out.push_back(std::move(ended[i].id));
    }
    return out;
}

void blobsOf(const v1::JobSpec& spec, std::set<std::string>* out) {
    const v1::SceneManifest& m = spec.manifest();
    if (m.has_scene()) out->insert(m.scene().digest().sha256());
    for (const v1::SceneFile& f : m.files()) out->insert(f.digest().sha256());
    if (spec.has_reference()) out->insert(spec.reference().sha256());
}

std::string_view jobOfResultFile(std::string_view name) { return name.substr(0, name.find('.')); }

grpc::Status unknownJob(const std::string& id) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND,
                        fmt::format("no job '{}' (never submitted here, deleted, or ended "
                                    "longer ago than --retain-jobs/--retain-seconds keep)",
                                    id.substr(0, 128)));
}

void BlobHolds::hold(const std::string& sha256, Clock::time_point now) {
    until_[sha256] = now + grace_;
}

void BlobHolds::unpin(const std::string& sha256) {
    if (auto it = pins_.find(sha256); it != pins_.end() && --it->second == 0) pins_.erase(it);
}

bool BlobHolds::held(const std::string& sha256, Clock::time_point now) const {
    if (pins_.count(sha256)) return true;
    auto it = until_.find(sha256);
    return it != until_.end() && it->second > now;
}

void BlobHolds::prune(Clock::time_point now) {
    for (auto it = until_.begin(); it != until_.end();)
        it = it->second <= now ? until_.erase(it) : std::next(it);
}

void Coordinator::holdBlob(const Digest& d) {
    std::lock_guard<std::mutex> g(mu_);
    blobHolds_.hold(d.sha256);
}

std::shared_ptr<void> Coordinator::pinBlobsOf(const v1::JobSpec& spec) {
    auto named = std::make_shared<std::set<std::string>>();
    blobsOf(spec, named.get());
    std::lock_guard<std::mutex> g(mu_);
    for (const std::string& sha : *named) blobHolds_.pin(sha);
    return std::shared_ptr<void>(named.get(), [this, named](void*) {
        std::lock_guard<std::mutex> g(mu_);
        for (const std::string& sha : *named) blobHolds_.unpin(sha);
    });
}

void Coordinator::jobFiles(const Job& j, std::vector<fs::path>* out) const {
    const std::string& id = j.rec.id;
    out->push_back(jobDir(id));
    for (const std::string& f : {j.rec.resultExr, j.rec.resultPng})
        if (!f.empty()) out->emplace_back(f);
    out->push_back(resultsDir_ / (id + ".exr"));
    out->push_back(resultsDir_ / (id + ".png"));
    out->push_back(resultsDir_ / (id + ".partial.exr"));
    out->push_back(logPath(id));
    out->push_back(logPath(id).string() + ".tmp");
}

size_t Coordinator::collectBlobs(const std::set<std::string>& candidates) {
    std::set<std::string> used;
    for (const auto& [id, j] : jobs_.all()) blobsOf(j->rec.spec, &used);
    const auto now = Clock::now();
    size_t removed = 0;
    for (const std::string& sha : candidates) {
        if (used.count(sha) || blobHolds_.held(sha, now) || !isValidSha256Hex(sha)) continue;
        // Under the lock, so that a FindMissingBlobs or SubmitJob either holds the blob before
        // this looks or finds it gone (and uploads it again).
        std::error_code ec;
        if (!fs::remove(blobs_.dir() / sha, ec)) continue;
        ++removed;
        try {
            store_->deleteBlob(sha);
        } catch (const std::exception& e) {
            storage_.failed("removing blob " + sha + " from the index", e.what());
        }
    }
    return removed;
}

void Coordinator::applyRetention() {
    std::vector<fs::path> files;
    size_t removed = 0, blobs = 0;
    {
        std::lock_guard<std::mutex> g(mu_);
        blobHolds_.prune();
        if (!opts_.retention.limited()) return;
        std::vector<EndedJob> ended;
        for (const auto& [id, j] : jobs_.all())
            if (farm::isTerminal(j->rec.state))
                ended.push_back({id, j->rec.finishedUnix, j->order});
        if (ended.size() <= opts_.retention.maxJobs && opts_.retention.maxSeconds <= 0) return;
        std::set<std::string> candidates;
        std::unordered_set<std::string> removedIds;
        for (const std::string& id :
             beyondRetention(std::move(ended), opts_.retention, farm::nowUnix())) {
            Job* j = jobs_.find(id);
            // A merge being synced, a checkpoint or a partial image being written hold the job
            // without the lock: it goes at a later pass.
            if (!j || !j->inflight.empty() || j->checkpointing || j->partialPending ||
                j->writingResult)
                continue;
            try {
                store_->deleteJob(id);
            } catch (const std::exception& e) {
                storage_.failed("removing job " + id, e.what());
                break;  // kept whole, in memory and on disk, until the database takes writes
            }
            jobFiles(*j, &files);
            blobsOf(j->rec.spec, &candidates);
            spdlog::debug("job={} event=retired state={}", id, farm::stateName(j->rec.state));
            jobs_.erase(id);
            removedIds.insert(id);
            ++removed;
        }
        if (removed == 0) return;
        leases_.forgetJobs(removedIds);
        jobsRetired_ += removed;
        // Watchers of a removed job wake up and find it gone.
        eventCv_.notify_all();
        blobs = collectBlobs(candidates);
    }
    for (const fs::path& f : files) {
        std::error_code ec;
        fs::remove_all(f, ec);
    }
    spdlog::info(
        "event=retention removed_jobs={} removed_blobs={} retain_jobs={} "
        "retain_seconds={}",
        removed, blobs, opts_.retention.maxJobs, opts_.retention.maxSeconds);
}

void Coordinator::sweepStateFolder() {
    std::lock_guard<std::mutex> g(mu_);
    std::error_code ec;
    size_t files = 0;
    // What a crash between a job's removal and its files' left, or files of jobs whose
    // records are gone: results and journal folders of jobs the coordinator does not know.
    for (auto& e : fs::directory_iterator(resultsDir_, ec)) {
        if (jobs_.find(std::string(jobOfResultFile(e.path().filename().string())))) continue;
        std::error_code rec;
        files += fs::remove_all(e.path(), rec) > 0;
    }
    for (auto& e : fs::directory_iterator(jobsDir_, ec)) {
        const Job* j = jobs_.find(e.path().filename().string());
        if (j && !farm::isTerminal(j->rec.state)) continue;
        std::error_code rec;
        files += fs::remove_all(e.path(), rec) > 0;
    }
    // Blobs no job references. No client can be between its questions and its submission
    // while the coordinator starts: none is held.
    std::set<std::string> candidates;
    for (auto& e : fs::directory_iterator(blobs_.dir(), ec))
        if (e.is_regular_file()) candidates.insert(e.path().filename().string());
    const size_t blobs = collectBlobs(candidates);
    if (files + blobs > 0)
        spdlog::info("event=state-swept removed_files={} removed_blobs={}", files, blobs);
}

}  // namespace tessera::coord
