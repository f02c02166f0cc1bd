#include "spec_check.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <set>

#include "guide_training.h"
#include "scene_facts.h"
#include "scheduling.h"
#include "tile_check.h"

namespace tessera::coord {

using grpc::Status;
using grpc::StatusCode;

uint64_t physicalMemoryBytes() {
    long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGE_SIZE);
    return pages > 0 && size > 0 ? uint64_t(pages) * uint64_t(size) : uint64_t(8) << 30;
}

Limits resolveLimits(Limits l) {
    if (l.maxMemory == 0) l.maxMemory = physicalMemoryBytes() / 2;
    if (l.maxJobMemory == 0) l.maxJobMemory = l.maxMemory;
    return l;
}

uint64_t jobMemoryBytes(const v1::JobSpec& s) {
    const uint64_t w = uint64_t(std::max(0, s.width())), h = uint64_t(std::max(0, s.height()));
    const uint64_t side = uint64_t(s.tile_size() > 0 ? s.tile_size() : 32);
    // Without filter facts, the widest border a worker's tile is allowed to have.
    const uint64_t border = s.has_filter() ? uint64_t(std::clamp(s.filter().border(), 0, 16)) : 16;
    // job::JobImage: Σ w·L, Σ w (doubles) and a count per pixel (36 bytes), the own-tile
    // sums (7 doubles), pass counts (4) and the normalised sums (5 doubles): 136 bytes; plus
    // a float RGB image when a result or preview is resolved (12).
    uint64_t bytes = w * h * (136 + 12);
    // Each tile's own Σ w·L, Σ w over its region (4 doubles a pixel), the border included.
    const uint64_t tx = (w + side - 1) / side, ty = (h + side - 1) / side;
    const uint64_t rw = std::min(side, w) + 2 * border, rh = std::min(side, h) + 2 * border;
    bytes += tx * ty * rw * rh * 32;
    // Tiles being decoded (float RGBW + a count per region pixel), a few at a time.
    bytes += 4 * rw * rh * 20;
    // A reference: kept as a float image (12 bytes a pixel); while it is decoded, also its
    // blob's bytes and the decoded tile (20 each at most).
    if (s.has_reference()) bytes += w * h * 52;
    // Per unit: its state and its place in the pending set.
    const uint64_t perPass = s.pass_spp() ? s.pass_spp() : std::max<uint64_t>(1, (s.spp() + 7) / 8);
    bytes += tx * ty * ((s.spp() + perPass - 1) / perPass) * 64;
    // A path_guided job's training (guide_training.h): the guide, the iteration's statistics
    // (3.5 times the guide), the current and the previous guide's blobs and the guide being
    // learnt, each bounded by the guide's bound.
    if (s.has_guide()) bytes += 7 * std::min<uint64_t>(s.guide().max_guide_bytes(), 1ull << 40);
    return bytes;
}

std::string checkText(const std::string& s, size_t max, const char* what) {
    if (s.size() > max)
        return fmt::format("the {} has {} bytes; at most {} are accepted", what, s.size(), max);
    for (unsigned char c : s)
        if (c < 0x20 || c == 0x7f) return fmt::format("the {} holds a control character", what);
    return {};
}

std::string checkManifestPath(const std::string& p) { return farm::manifestPathProblem(p); }

namespace {

Status invalidSpec(std::string msg) { return Status(StatusCode::INVALID_ARGUMENT, std::move(msg)); }

// The spec's size and shape before anything is derived from it: its whole size, then what a
// field may hold (strings, the camera's matrices); fields this coordinator does not know go.
Status checkShape(v1::JobSpec& spec, const Limits& lim) {
    if (const size_t bytes = spec.ByteSizeLong(); bytes > lim.maxSpecBytes)
        return invalidSpec(
            fmt::format("the job spec has {} bytes; this coordinator accepts at most {} "
                        "(--max-spec-bytes)",
                        bytes, lim.maxSpecBytes));
    // What is kept (in memory, in the database, for as long as the job is) is only what this
    // coordinator reads.
    spec.DiscardUnknownFields();
    for (auto [text, max, what] :
         {std::tuple{&spec.name(), kMaxNameBytes, "job name"},
          std::tuple{&spec.integrator(), kMaxIdentifierBytes, "integrator name"},
          std::tuple{&spec.integrator_name(), kMaxIdentifierBytes, "integrator name"},
          std::tuple{&spec.sampler(), kMaxIdentifierBytes, "sampler name"},
          std::tuple{&spec.reference_name(), kMaxNameBytes, "reference name"}})
        if (std::string bad = checkText(*text, max, what); !bad.empty()) return invalidSpec(bad);
    if (std::string bad = checkTags(spec.require_tags(), "required tag"); !bad.empty())
        return invalidSpec(bad);
    for (auto [m, what] : {std::pair{&spec.world_to_camera(), "world_to_camera"},
                           std::pair{&spec.world_to_ndc(), "world_to_ndc"}}) {
        if (!m->empty() && m->size() != 16)
            return invalidSpec(
                fmt::format("{} holds {} floats; a 4x4 matrix has 16 (or none)", what, m->size()));
        for (float v : *m)
            if (!std::isfinite(v)) return invalidSpec(fmt::format("{} holds {}", what, v));
    }
    return Status::OK;
}

// Empty when the facts can be those of a filter, else what is wrong with them.
std::string checkFilterFacts(const v1::FilterFacts& f) {
    if (f.border() < 0 || f.border() > kMaxFilterBorder || !std::isfinite(f.weight_min()) ||
        !std::isfinite(f.weight_max()) || f.weight_min() > f.weight_max() || f.weight_max() <= 0 ||
        f.weight_max() > 1e6f || f.weight_min() < -1e6f)
        return fmt::format(
            "filter has a border of {} pixels and weights in [{}, {}] (a border of 0 to {} "
            "pixels and finite weights up to 1e6 are expected)",
            f.border(), f.weight_min(), f.weight_max(), kMaxFilterBorder);
    return {};
}

// The job's filter facts from its scene file, in place of any the client sent: each unit's
// region and the sign of its values rest on them (Job::contract), so they come from the bytes
// the workers render. Likewise its integrator's training (guide_training.h).
Status takeFactsFromScene(v1::JobSpec& spec, const BlobReader& readBlob) {
    const v1::SceneFile& scene = spec.manifest().scene();
    if (scene.digest().size_bytes() > kMaxSceneXmlBytes)
        return invalidSpec(
            fmt::format("the scene file '{}' has {} bytes; the coordinator reads scene files of "
                        "at most {} (meshes and textures are files of their own)",
                        scene.path(), scene.digest().size_bytes(), kMaxSceneXmlBytes));
    std::string xml;
    try {
        xml = readBlob(farm::fromProto(scene.digest()));
    } catch (const std::exception& e) {
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("cannot read the scene file '{}': {}", scene.path(), e.what()));
    }
    FilterShape shape;
    if (std::string bad = readSceneFilter(xml, scene.path(), &shape); !bad.empty())
        return invalidSpec("the scene's reconstruction filter cannot be read: " + bad);
    *spec.mutable_filter() = filterFactsOf(shape);
    if (std::string bad = checkFilterFacts(spec.filter()); !bad.empty())
        return invalidSpec(fmt::format("the scene's {} {}", filterTypeName(shape.type), bad));
    spec.clear_guide();
    SceneIntegrator integrator;
    if (std::string bad = readSceneIntegrator(xml, scene.path(), &integrator); !bad.empty())
        return invalidSpec("the scene's integrator cannot be read: " + bad);
    std::optional<v1::GuideFacts> guide;
    if (std::string bad = guideFactsOf(integrator, spec.integrator(), scene.path(), &guide);
        !bad.empty())
        return invalidSpec(bad);
    if (guide) *spec.mutable_guide() = *guide;
    if (spec.has_guide()) {
        // Training units are numbered by tile (GuideTraining).
        const uint64_t ts = uint64_t(spec.tile_size() > 0 ? spec.tile_size() : 32);
        const uint64_t tiles =
            ((uint64_t(spec.width()) + ts - 1) / ts) * ((uint64_t(spec.height()) + ts - 1) / ts);
        if (tiles > GuideTraining::kMaxTiles)
            return invalidSpec(fmt::format("a path_guided job trains over at most {} tiles, not {}",
                                           GuideTraining::kMaxTiles, tiles));
    }
    return Status::OK;
}

// The image's size, samples, target error, tile size and camera convention; fills in the
// tile size and bounds the pass by the samples.
Status checkImage(v1::JobSpec& spec, const Limits& lim) {
    if (spec.width() <= 0 || spec.height() <= 0)
        return invalidSpec(fmt::format("bad image size {}x{}", spec.width(), spec.height()));
    if (spec.width() > lim.maxResolution || spec.height() > lim.maxResolution)
        return invalidSpec(
            fmt::format("the image is {}x{}; this coordinator renders at most {} pixels "
                        "per side (--max-resolution)",
                        spec.width(), spec.height(), lim.maxResolution));
    if (spec.spp() == 0) return invalidSpec("spp must be positive");
    if (spec.spp() > lim.maxSpp)
        return invalidSpec(fmt::format("{} samples per pixel asked; the limit is {} (--max-spp)",
                                       spec.spp(), lim.maxSpp));
    if (!(spec.target_error() >= 0) || !std::isfinite(spec.target_error()))
        return invalidSpec(
            fmt::format("the target error must be a positive number, not {}", spec.target_error()));
    if (spec.tile_size() < 0) return invalidSpec("bad tile size");
    if (!spec.camera_convention().empty() && spec.camera_convention() != "nori" &&
        spec.camera_convention() != "nori2015")
        return invalidSpec("the camera convention must be \"nori\" or \"nori2015\"");
    if (spec.tile_size() == 0) spec.set_tile_size(32);
    if (spec.pass_spp() > spec.spp()) spec.set_pass_spp(spec.spp());
    return Status::OK;
}

// The reference and the manifest's files: their number, bytes, paths and digests, each
// uploaded.
Status checkFiles(const v1::JobSpec& spec, const Limits& lim,
                  const std::function<bool(const Digest&)>& hasBlob) {
    if (spec.has_reference()) {
        Digest d = farm::fromProto(spec.reference());
        if (!isValidSha256Hex(d.sha256)) return invalidSpec("the reference has a malformed digest");
        if (!hasBlob(d))
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("the reference blob {} has not been uploaded", d.str()));
    }
    if (!spec.has_manifest() || !spec.manifest().has_scene())
        return invalidSpec("the job has no scene");
    std::vector<const v1::SceneFile*> files{&spec.manifest().scene()};
    for (const auto& f : spec.manifest().files()) files.push_back(&f);
    if (files.size() > lim.maxFilesPerJob)
        return invalidSpec(
            fmt::format("the job has {} files; the limit is {} (--max-files-per-job)", files.size(),
                        lim.maxFilesPerJob));
    uint64_t jobBytes = 0;
    for (const v1::SceneFile* f : files) jobBytes += f->digest().size_bytes();
    if (jobBytes > lim.maxJobBytes)
        return Status(
            StatusCode::RESOURCE_EXHAUSTED,
            fmt::format("the job's files hold {} bytes; the limit is {} (--max-job-bytes)",
                        jobBytes, lim.maxJobBytes));
    std::set<std::string> paths;
    for (const v1::SceneFile* f : files) {
        if (std::string bad = checkManifestPath(f->path()); !bad.empty()) return invalidSpec(bad);
        if (!paths.insert(f->path()).second)
            return invalidSpec(fmt::format("scene file '{}' is listed twice", f->path()));
        Digest d = farm::fromProto(f->digest());
        if (!isValidSha256Hex(d.sha256))
            return invalidSpec(fmt::format("'{}' has a malformed digest", f->path()));
        if (!hasBlob(d))
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("blob {} ('{}') has not been uploaded", d.str(), f->path()));
    }
    return Status::OK;
}

}  // namespace

Status checkSpec(v1::JobSpec& spec, const Limits& lim,
                 const std::function<bool(const Digest&)>& hasBlob, const BlobReader& readBlob) {
    if (Status st = checkShape(spec, lim); !st.ok()) return st;
    if (Status st = checkImage(spec, lim); !st.ok()) return st;
    if (Status st = checkFiles(spec, lim, hasBlob); !st.ok()) return st;
    if (Status st = takeFactsFromScene(spec, readBlob); !st.ok()) return st;
    if (spec.name().empty()) {
        std::string base = std::filesystem::path(spec.manifest().scene().path()).filename();
        spec.set_name(base.substr(0, kMaxNameBytes));
    }
    const uint64_t mem = jobMemoryBytes(spec);
    if (mem > lim.maxJobMemory)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("a {}x{} job needs {:.2f} GiB of merge buffers; one job may use "
                                  "{:.2f} GiB (--max-job-memory)",
                                  spec.width(), spec.height(), double(mem) / double(1 << 30),
                                  double(lim.maxJobMemory) / double(1 << 30)));
    return Status::OK;
}

}  // namespace tessera::coord
