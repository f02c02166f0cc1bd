// Retention of ended jobs and the blobs garbage collection spares (retention.h): the
// policy's pure parts, which StateFolder applies.
#include "retention.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>

namespace tessera::coord {

std::vector<std::string> beyondRetention(std::vector<EndedJob> ended, const RetentionPolicy& p,
                                         double nowUnix) {
    std::vector<std::string> out;
    // Latest ended first: the first maxJobs are the ones a count limit keeps, and the first
    // whose bytes fit the ones a byte limit keeps.
    std::sort(ended.begin(), ended.end(), [](const EndedJob& a, const EndedJob& b) {
        return a.endedUnix != b.endedUnix ? a.endedUnix > b.endedUnix : a.seq > b.seq;
    });
    uint64_t bytes = 0;
    for (size_t i = 0; i < ended.size(); ++i) {
        bytes += ended[i].bytes;
        const bool tooMany = p.maxJobs > 0 && i >= p.maxJobs;
        const bool tooOld = p.maxSeconds > 0 && nowUnix - ended[i].endedUnix > p.maxSeconds;
        const bool tooBig = p.maxBytes > 0 && i > 0 && bytes > p.maxBytes;
        if (tooMany || tooOld || tooBig) out.push_back(std::move(ended[i].id));
    }
    return out;
}

bool withinRetention(const std::vector<EndedJob>& ended, const RetentionPolicy& p) {
    if (p.maxSeconds > 0 || (p.maxJobs > 0 && ended.size() > p.maxJobs)) return false;
    if (p.maxBytes == 0 || ended.size() <= 1) return true;
    uint64_t bytes = 0;
    for (const EndedJob& e : ended) bytes += e.bytes;
    return bytes <= p.maxBytes;
}

uint64_t endedJobBytes(const JobRecord& rec, size_t units,
                       const std::vector<std::filesystem::path>& files) {
    namespace fs = std::filesystem;
    // The row and its texts beside the spec; a unit's history is a few varints.
    uint64_t bytes = 256 + rec.spec.ByteSizeLong() + rec.id.size() + rec.client.size() +
                     rec.error.size() + rec.resultExr.size() + rec.resultPng.size() +
                     uint64_t(units) * 12;
    for (const auto& [worker, n] : rec.workerFailures) bytes += worker.size() + 8;
    std::set<fs::path> seen;
    for (const fs::path& f : files) {
        if (!seen.insert(f).second) continue;
        std::error_code ec;
        const fs::file_status st = fs::symlink_status(f, ec);
        if (ec) continue;
        if (fs::is_regular_file(st)) {
            const uintmax_t n = fs::file_size(f, ec);
            if (!ec) bytes += n;
        } else if (fs::is_directory(st)) {
            for (auto it = fs::recursive_directory_iterator(f, ec);
                 !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
                if (std::error_code fe; it->is_regular_file(fe)) {
                    const uintmax_t n = it->file_size(fe);
                    if (!fe) bytes += n;
                }
        }
    }
    return bytes;
}

uint64_t EndedJobBytes::of(const std::string& id, double endedUnix, bool settled,
                           const std::function<uint64_t()>& measure) {
    auto it = known_.find(id);
    if (it != known_.end() && it->second.endedUnix == endedUnix) {
        it->second.seen = true;
        return it->second.bytes;
    }
    const uint64_t bytes = measure();
    if (settled)
        known_[id] = Entry{endedUnix, bytes, true};
    else if (it != known_.end())
        known_.erase(it);
    return bytes;
}

void EndedJobBytes::prune() {
    for (auto it = known_.begin(); it != known_.end();) {
        if (!it->second.seen) {
            it = known_.erase(it);
        } else {
            it->second.seen = false;
            ++it;
        }
    }
}

void blobsOf(const v1::JobSpec& spec, std::set<std::string>* out) {
    const v1::SceneManifest& m = spec.manifest();
    if (m.has_scene()) out->insert(m.scene().digest().sha256());
    for (const v1::SceneFile& f : m.files()) out->insert(f.digest().sha256());
    if (spec.has_reference()) out->insert(spec.reference().sha256());
}

std::string_view jobOfResultFile(std::string_view name) { return name.substr(0, name.find('.')); }

grpc::Status unknownJob(const std::string& id) {
    return grpc::Status(
        grpc::StatusCode::NOT_FOUND,
        fmt::format("no job '{}' (never submitted here, deleted, or ended "
                    "longer ago than --retain-jobs, --retain-seconds or --max-ended-bytes keep)",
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

BlobPins::BlobPins(BlobHolds& holds, const v1::JobSpec& spec) : holds_(holds) {
    blobsOf(spec, &named_);
    for (const std::string& sha : named_) holds_.pin(sha);
}

BlobPins::~BlobPins() {
    for (const std::string& sha : named_) holds_.unpin(sha);
}

void BlobHolds::prune(Clock::time_point now) {
    for (auto it = until_.begin(); it != until_.end();)
        it = it->second <= now ? until_.erase(it) : std::next(it);
}

}  // namespace tessera::coord
