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
