// The worker's scenes: blobs fetched into its content-addressed cache (evicted beyond its
// limit, least recently used first), and a job's files laid out under their relative paths
// and loaded once per job.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "tessera/error.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "unit_log.h"
#include "worker.h"

namespace tessera::workersvc {

namespace fs = std::filesystem;

namespace {

// `s` with every occurrence of `part` removed.
std::string withoutAll(std::string s, const std::string& part) {
    if (part.empty()) return s;
    for (size_t p = s.find(part); p != std::string::npos; p = s.find(part, p))
        s.erase(p, part.size());
    return s;
}

}  // namespace

void Worker::fetchBlob(const Digest& d) {
    v1::FetchBlobRequest req;
    *req.mutable_digest() = farm::toProto(d);
    grpc::ClientContext ctx;
    ctx.set_deadline(after(std::chrono::minutes(10)));
    auto reader = stub_->FetchBlob(&ctx, req);
    farm::BlobDir::Writer w(blobs_, d);
    v1::FetchBlobReply chunk;
    while (reader->Read(&chunk)) w.append(chunk.data());
    grpc::Status s = reader->Finish();
    if (s.error_code() == grpc::StatusCode::UNAVAILABLE ||
        s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED)
        throw TransientError(fmt::format("cannot fetch blob {}: {}", d.str(), s.error_message()));
    if (!s.ok()) throwError("cannot fetch blob {}: {}", d.str(), s.error_message());
    w.commit();  // checks the digest
    ++fetchedBlobs_;
    fetchedBytes_ += d.size;
    ++metrics_.blobMisses;
    metrics_.blobFetchedBytes += d.size;
}

void Worker::evictCache(const std::set<std::string>& keep) {
    if (blobs_.totalBytes() <= opts_.cacheLimitBytes) return;
    std::vector<std::pair<fs::file_time_type, fs::path>> files;
    std::error_code ec;
    for (auto& e : fs::directory_iterator(blobs_.dir(), ec)) {
        std::string n = e.path().filename().string();
        if (isValidSha256Hex(n) && !keep.count(n))
            files.emplace_back(e.last_write_time(ec), e.path());
    }
    std::sort(files.begin(), files.end());
    uint64_t total = blobs_.totalBytes();
    for (auto& [t, p] : files) {
        if (total <= opts_.cacheLimitBytes) break;
        uint64_t sz = fs::file_size(p, ec);
        if (fs::remove(p, ec)) {
            total -= sz;
            spdlog::info("worker={} event=cache-evicted blob={}", workerId_, p.filename().string());
        }
    }
}

std::shared_ptr<Scene> Worker::reuseScene(const std::string& job) {
    for (size_t i = 0; i < scenes_.size(); ++i)
        if (scenes_[i].job == job) {
            LoadedScene l = scenes_[i];
            scenes_.erase(scenes_.begin() + ptrdiff_t(i));
            scenes_.push_back(l);
            ++metrics_.sceneReuses;
            if (UnitLog* log = UnitLog::current()) log->info("scene already loaded");
            return l.scene;
        }
    return nullptr;
}

void Worker::makeRoomForScene() {
    // An unloaded scene stays alive while a render thread still renders with it.
    while (!scenes_.empty() && scenes_.size() >= std::max<size_t>(1, opts_.maxScenes)) {
        std::error_code ec;
        fs::remove_all(opts_.cacheDir / "jobs" / scenes_.front().job, ec);
        spdlog::info("worker={} job={} event=scene-unloaded", workerId_, scenes_.front().job);
        scenes_.erase(scenes_.begin());
    }
}

fs::path Worker::sceneFiles(const v1::WorkUnit& unit, std::set<std::string>& keep) {
    const auto& m = unit.manifest();
    std::vector<const v1::SceneFile*> files{&m.scene()};
    for (const auto& f : m.files()) files.push_back(&f);
    uint64_t fetched = 0, cached = 0, fetchedBytes = 0;
    const auto f0 = Clock::now();
    for (const v1::SceneFile* f : files) {
        Digest d = farm::fromProto(f->digest());
        keep.insert(d.sha256);
        if (blobs_.has(d)) {
            ++cached;
            std::error_code ec;
            fs::last_write_time(blobs_.pathOf(d), fs::file_time_type::clock::now(), ec);
        } else {
            fetchBlob(d);
            ++fetched;
            fetchedBytes += d.size;
        }
    }
    cachedBlobs_ += cached;
    metrics_.blobHits += cached;
    // The scene's files at their original relative paths, so that its references resolve.
    fs::path dir = opts_.cacheDir / "jobs" / unit.job_id();
    std::error_code ec;
    fs::remove_all(dir, ec);
    for (const v1::SceneFile* f : files) {
        if (std::string bad = farm::manifestPathProblem(f->path()); !bad.empty())
            throwError("the job's manifest: {}", bad);
        fs::path dst = dir / f->path();
        fs::create_directories(dst.parent_path());
        fs::path src = blobs_.pathOf(farm::fromProto(f->digest()));
        fs::create_hard_link(src, dst, ec);
        if (ec) fs::copy_file(src, dst, fs::copy_options::overwrite_existing);
    }
    spdlog::info("worker={} job={} event=scene-files fetched={} cached={}", workerId_,
                 unit.job_id(), fetched, cached);
    if (UnitLog* log = UnitLog::current())
        log->info("scene files: {} fetched ({} bytes), {} cached, in {:.3f} s", fetched,
                  fetchedBytes, cached, std::chrono::duration<double>(Clock::now() - f0).count());
    return dir;
}

std::shared_ptr<Scene> Worker::loadJobScene(const v1::WorkUnit& unit, const fs::path& dir) {
    ParseOptions po;
    po.integratorOverride = unit.integrator();
    po.samplerOverride = unit.sampler();
    if (!unit.camera_convention().empty()) {
        auto c = parseCameraConvention(unit.camera_convention());
        if (!c) throwError("unknown camera convention '{}'", unit.camera_convention());
        po.cameraConvention = *c;
    }
    po.compactBvh = opts_.compactBvh;
    // The job's image size is the one its client asked for (`submit --resolution`, else the
    // scene's as the client parsed it): the tiles must be of that image.
    po.widthOverride = unit.width();
    po.heightOverride = unit.height();
    std::shared_ptr<Scene> scene;
    try {
        scene = loadScene((dir / unit.manifest().scene().path()).string(), po);
    } catch (const SceneError& e) {
        // Name files as the client knows them, not by the worker's cache folder.
        SourceLoc loc = e.where();
        loc.file = withoutAll(loc.file, dir.string() + "/");
        throw SceneError(loc, withoutAll(e.bareMessage(), dir.string() + "/"));
    } catch (const std::exception& e) {
        throw Error(withoutAll(e.what(), dir.string() + "/"));
    }
    return scene;
}

std::shared_ptr<Scene> Worker::prepareScene(const v1::WorkUnit& unit) {
    std::lock_guard<std::mutex> sceneLock(sceneMu_);
    if (std::shared_ptr<Scene> loaded = reuseScene(unit.job_id())) return loaded;
    makeRoomForScene();
    std::set<std::string> keep;
    const fs::path dir = sceneFiles(unit, keep);
    auto t0 = Clock::now();
    std::shared_ptr<Scene> scene = loadJobScene(unit, dir);
    scenes_.push_back({unit.job_id(), scene});
    auto loadTime = Clock::now() - t0;
    ++metrics_.sceneLoads;
    metrics_.sceneLoadMicros +=
        uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(loadTime).count());
    spdlog::info("worker={} job={} event=scene-loaded seconds={:.3f} integrator={} bvh={}",
                 workerId_, unit.job_id(), std::chrono::duration<double>(loadTime).count(),
                 scene->integrator()->pluginName(), opts_.compactBvh ? "compact" : "fast");
    if (UnitLog* log = UnitLog::current())
        log->info("scene loaded in {:.3f} s (integrator {}, {} BVH)",
                  std::chrono::duration<double>(loadTime).count(),
                  scene->integrator()->pluginName(), opts_.compactBvh ? "compact" : "fast");
    evictCache(keep);
    metrics_.blobCacheBytes = blobs_.totalBytes();
    return scene;
}

}  // namespace tessera::workersvc
