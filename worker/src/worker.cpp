#include "worker.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <thread>

#include "tessera/convergence.h"
#include "tessera/error.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "tessera/weighted_tile.h"

namespace tessera::workersvc {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

std::chrono::system_clock::time_point after(std::chrono::milliseconds d) {
    return std::chrono::system_clock::now() + d;
}

// A failure of the connection rather than of the unit: not worth an attempt of the unit's
// retry budget. The lease is left to expire and the unit goes back to the queue.
class TransientError : public Error {
public:
    using Error::Error;
};

// `s` with every occurrence of `part` removed.
std::string eraseAll(std::string s, const std::string& part) {
    if (part.empty()) return s;
    for (size_t p = s.find(part); p != std::string::npos; p = s.find(part, p))
        s.erase(p, part.size());
    return s;
}

}  // namespace

Worker::Worker(WorkerOptions opts) : opts_(std::move(opts)), blobs_(opts_.cacheDir / "blobs") {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
    args.SetMaxSendMessageSize(farm::kMaxMessageBytes);
    // Reconnect quickly once the coordinator is back; our own loop adds the backoff.
    args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
    channel_ = farm::makeChannel(opts_.coordinator, opts_.security, args);
    stub_ = v1::WorkerService::NewStub(channel_);
    metrics_.threads = opts_.threads > 0 ? opts_.threads : int(std::thread::hardware_concurrency());
    metrics_.blobCacheBytes = blobs_.totalBytes();
}

Worker::~Worker() = default;

void Worker::stop() {
    stop_ = true;
    std::lock_guard<std::mutex> g(mu_);
    if (pollCtx_) pollCtx_->TryCancel();
    cv_.notify_all();
    hbCv_.notify_all();
}

bool Worker::sleepUnlessStopped(std::chrono::milliseconds d) {
    std::unique_lock<std::mutex> lk(mu_);
    return !cv_.wait_for(lk, d, [&] { return stop_.load(); });
}

bool Worker::registerWithBackoff() {
    auto backoff = std::chrono::milliseconds(100);
    while (!stop_) {
        v1::RegisterWorkerRequest req;
        req.set_name(opts_.name);
        req.set_threads(opts_.threads > 0 ? opts_.threads
                                          : int(std::thread::hardware_concurrency()));
        req.set_memory_bytes(uint64_t(sysconf(_SC_PHYS_PAGES)) * uint64_t(sysconf(_SC_PAGE_SIZE)));
        req.set_version(TESSERA_VERSION);
        v1::RegisterWorkerReply rep;
        grpc::ClientContext ctx;
        ctx.set_deadline(after(std::chrono::seconds(5)));
        grpc::Status s = stub_->RegisterWorker(&ctx, req, &rep);
        if (s.ok()) {
            std::lock_guard<std::mutex> g(mu_);
            workerId_ = rep.worker_id();
            metrics_.registered = 1;
            heartbeatInterval_ =
                std::chrono::milliseconds(std::max(10u, rep.heartbeat_interval_ms()));
            spdlog::info("worker={} event=registered coordinator={} lease_ttl_ms={}", workerId_,
                         opts_.coordinator, rep.lease_ttl_ms());
            return true;
        }
        // A refused token will not become valid by retrying: stop so that the operator (or
        // the container runtime's restart counter) sees it.
        if (s.error_code() == grpc::StatusCode::UNAUTHENTICATED ||
            s.error_code() == grpc::StatusCode::PERMISSION_DENIED) {
            spdlog::error("event=refused coordinator={} error=\"{}\"", opts_.coordinator,
                          s.error_message());
            refused_ = true;
            return false;
        }
        spdlog::warn("event=register-failed coordinator={} error=\"{}\" retry_ms={}",
                     opts_.coordinator, s.error_message(), backoff.count());
        if (!sleepUnlessStopped(backoff)) return false;
        backoff = std::min(backoff * 2, std::chrono::milliseconds(5000));
    }
    return false;
}

void Worker::heartbeatLoop() {
    std::unique_lock<std::mutex> lk(mu_);
    while (!stop_ || !currentLease_.empty() || !outbox_.empty()) {
        hbCv_.wait_for(lk, heartbeatInterval_);
        if ((currentLease_.empty() && outbox_.empty()) || workerId_.empty()) {
            if (stop_) break;
            continue;
        }
        v1::HeartbeatRequest req;
        req.set_worker_id(workerId_);
        if (!currentLease_.empty()) req.add_lease_ids(currentLease_);
        for (const Outgoing& o : outbox_) req.add_lease_ids(o.leaseId);
        std::string lease = currentLease_;
        lk.unlock();
        v1::HeartbeatReply rep;
        grpc::ClientContext ctx;
        ctx.set_deadline(after(std::chrono::seconds(2)));
        grpc::Status s = stub_->Heartbeat(&ctx, req, &rep);
        lk.lock();
        if (!s.ok()) {
            spdlog::warn("worker={} lease={} event=heartbeat-failed error=\"{}\"", workerId_, lease,
                         s.error_message());
        } else if (!lease.empty() && lease == currentLease_ && !currentRevoked_ && !sending_ &&
                   std::find(rep.revoked_lease_ids().begin(), rep.revoked_lease_ids().end(),
                             lease) != rep.revoked_lease_ids().end()) {
            currentRevoked_ = true;
            spdlog::warn("worker={} lease={} event=lease-revoked", workerId_, lease);
        }
    }
}

int Worker::run() {
    std::thread hb([this] { heartbeatLoop(); });
    std::thread sender([this] { senderLoop(); });
    auto backoff = std::chrono::milliseconds(100);
    while (!stop_) {
        if (workerId_.empty() && !registerWithBackoff()) break;
        v1::LeaseWorkRequest req;
        req.set_worker_id(workerId_);
        req.set_wait_ms(uint32_t(opts_.pollWait.count()));
        v1::LeaseWorkReply rep;
        grpc::ClientContext ctx;
        ctx.set_deadline(after(opts_.pollWait + std::chrono::seconds(5)));
        {
            std::lock_guard<std::mutex> g(mu_);
            if (stop_) break;
            pollCtx_ = &ctx;
        }
        grpc::Status s = stub_->LeaseWork(&ctx, req, &rep);
        {
            std::lock_guard<std::mutex> g(mu_);
            pollCtx_ = nullptr;
        }
        if (stop_ && !rep.has_work()) break;
        if (s.error_code() == grpc::StatusCode::NOT_FOUND) {
            spdlog::warn("worker={} event=forgotten error=\"{}\"", workerId_, s.error_message());
            std::lock_guard<std::mutex> g(mu_);
            workerId_.clear();
            metrics_.registered = 0;
            continue;
        }
        if (!s.ok()) {
            spdlog::warn("worker={} event=lease-failed error=\"{}\" retry_ms={}", workerId_,
                         s.error_message(), backoff.count());
            sleepUnlessStopped(backoff);
            backoff = std::min(backoff * 2, std::chrono::milliseconds(5000));
            continue;
        }
        backoff = std::chrono::milliseconds(100);
        if (rep.has_work()) process(rep);
    }
    {
        // What is rendered is not lost to a stop: the sender delivers the outbox first.
        std::unique_lock<std::mutex> lk(mu_);
        stop_ = true;
        cv_.notify_all();
        outCv_.wait(lk, [&] { return outbox_.empty(); });
        senderStop_ = true;
        outCv_.notify_all();
        hbCv_.notify_all();
    }
    sender.join();
    hb.join();
    deregister();
    metrics_.registered = 0;
    spdlog::info("worker={} event=stopped fetched_blobs={} fetched_bytes={} cached_blobs={}",
                 workerId_, fetchedBlobs_, fetchedBytes_, cachedBlobs_);
    return refused_ ? 3 : 0;
}

void Worker::deregister() {
    // Without this the coordinator shows a stopped worker online until its heartbeats are
    // missed for long enough. Best effort: a coordinator that is away learns it that way.
    if (workerId_.empty() || refused_) return;
    v1::DeregisterWorkerRequest req;
    req.set_worker_id(workerId_);
    v1::DeregisterWorkerReply rep;
    grpc::ClientContext ctx;
    ctx.set_deadline(after(std::chrono::seconds(2)));
    grpc::Status s = stub_->DeregisterWorker(&ctx, req, &rep);
    if (s.ok())
        spdlog::info("worker={} event=deregistered", workerId_);
    else
        spdlog::warn("worker={} event=deregister-failed error=\"{}\"", workerId_,
                     s.error_message());
}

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

void Worker::prepareScene(const v1::WorkUnit& unit) {
    for (size_t i = 0; i < scenes_.size(); ++i)
        if (scenes_[i].job == unit.job_id()) {
            LoadedScene l = scenes_[i];
            scenes_.erase(scenes_.begin() + ptrdiff_t(i));
            scenes_.push_back(l);
            scene_ = l.scene;
            ++metrics_.sceneReuses;
            return;
        }
    scene_.reset();
    while (!scenes_.empty() && scenes_.size() >= std::max<size_t>(1, opts_.maxScenes)) {
        std::error_code ec;
        fs::remove_all(opts_.cacheDir / "jobs" / scenes_.front().job, ec);
        spdlog::info("worker={} job={} event=scene-unloaded", workerId_, scenes_.front().job);
        scenes_.erase(scenes_.begin());
    }
    const auto& m = unit.manifest();
    std::vector<const v1::SceneFile*> files{&m.scene()};
    for (const auto& f : m.files()) files.push_back(&f);
    uint64_t fetched = 0, cached = 0;
    std::set<std::string> keep;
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
    auto t0 = Clock::now();
    std::shared_ptr<Scene> scene;
    try {
        scene = loadScene((dir / m.scene().path()).string(), po);
    } catch (const SceneError& e) {
        // Name files as the client knows them, not by the worker's cache folder.
        SourceLoc loc = e.where();
        loc.file = eraseAll(loc.file, dir.string() + "/");
        throw SceneError(loc, eraseAll(e.bareMessage(), dir.string() + "/"));
    } catch (const std::exception& e) {
        throw Error(eraseAll(e.what(), dir.string() + "/"));
    }
    scenes_.push_back({unit.job_id(), scene});
    scene_ = scene;
    auto loadTime = Clock::now() - t0;
    ++metrics_.sceneLoads;
    metrics_.sceneLoadMicros +=
        uint64_t(std::chrono::duration_cast<std::chrono::microseconds>(loadTime).count());
    spdlog::info("worker={} job={} event=scene-loaded seconds={:.3f} integrator={} bvh={}",
                 workerId_, unit.job_id(), std::chrono::duration<double>(loadTime).count(),
                 scene->integrator()->pluginName(), opts_.compactBvh ? "compact" : "fast");
    evictCache(keep);
    metrics_.blobCacheBytes = blobs_.totalBytes();
}

void Worker::sendCompletion(v1::CompleteWorkRequest& req, const std::string& jobId, uint32_t unit) {
    auto backoff = std::chrono::milliseconds(100);
    for (int attempt = 0; attempt < 8; ++attempt) {
        v1::CompleteWorkReply rep;
        grpc::ClientContext ctx;
        ctx.set_deadline(after(std::chrono::seconds(30)));
        grpc::Status s = stub_->CompleteWork(&ctx, req, &rep);
        if (s.ok()) {
            spdlog::log(rep.merged() ? spdlog::level::debug : spdlog::level::info,
                        "worker={} job={} unit={} lease={} event=completed merged={} note=\"{}\"",
                        workerId_, jobId, unit, req.lease_id(), rep.merged(), rep.note());
            return;
        }
        if (s.error_code() == grpc::StatusCode::NOT_FOUND) break;
        spdlog::warn("worker={} lease={} event=complete-failed error=\"{}\"", workerId_,
                     req.lease_id(), s.error_message());
        // Waiting out a stop would lose the unit anyway: retry even while stopping.
        std::this_thread::sleep_for(backoff);
        backoff = std::min(backoff * 2, std::chrono::milliseconds(3000));
    }
    spdlog::warn("worker={} lease={} event=result-lost", workerId_, req.lease_id());
}

void Worker::process(const v1::LeaseWorkReply& lease) {
    const v1::WorkUnit& u = lease.unit();
    {
        std::lock_guard<std::mutex> g(mu_);
        currentLease_ = lease.lease_id();
        currentRevoked_ = false;
        sending_ = false;
    }
    spdlog::debug("worker={} job={} unit={} lease={} event=leased", workerId_, u.job_id(), u.unit(),
                  lease.lease_id());
    v1::CompleteWorkRequest req;
    req.set_worker_id(workerId_);
    req.set_lease_id(lease.lease_id());
    std::unique_ptr<WeightedTile> result;
    auto t0 = Clock::now();
    // The process's CPU time: the render threads, and the sender encoding the previous
    // result meanwhile (a cost of the farm too). The job's convergence log sums these.
    const double cpu0 = processCpuSeconds();
    try {
        if (opts_.unitDelay.count() > 0) std::this_thread::sleep_for(opts_.unitDelay);
        prepareScene(u);
        Rect tile{u.tile().x0(), u.tile().y0(), u.tile().x1(), u.tile().y1()};
        auto out = std::make_unique<WeightedTile>();
        auto r0 = Clock::now();
        metrics_.busyThreads = metrics_.threads.load();
        try {
            renderTileParallel(*scene_, tile, SampleRange{u.sample_begin(), u.sample_end()},
                               u.seed(), *out);
        } catch (...) {
            metrics_.busyThreads = 0;
            throw;
        }
        metrics_.busyThreads = 0;
        metrics_.renderMicros += uint64_t(
            std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - r0).count());
        ++metrics_.unitsDone;
        metrics_.samples += uint64_t(tile.area()) * (u.sample_end() - u.sample_begin());
        metrics_.invalidSamples += out->invalidSamples;
        result = std::move(out);
    } catch (const TransientError& e) {
        spdlog::warn("worker={} job={} unit={} lease={} event=unit-abandoned error=\"{}\"",
                     workerId_, u.job_id(), u.unit(), lease.lease_id(), e.what());
        ++metrics_.unitsAbandoned;
        std::lock_guard<std::mutex> g(mu_);
        currentLease_.clear();
        return;
    } catch (const std::exception& e) {
        spdlog::warn("worker={} job={} unit={} event=unit-failed error=\"{}\"", workerId_,
                     u.job_id(), u.unit(), e.what());
        req.set_error(e.what());
        ++metrics_.unitsFailed;
    }
    req.set_render_seconds(std::chrono::duration<double>(Clock::now() - t0).count());
    req.set_cpu_seconds(std::max(0.0, processCpuSeconds() - cpu0));
    {
        std::lock_guard<std::mutex> g(mu_);
        sending_ = true;
    }
    // Sent even when the lease was revoked meanwhile: the coordinator is the one that
    // decides what is merged, and counts what it drops.
    post(std::move(req), u, std::move(result));
}

void Worker::post(v1::CompleteWorkRequest req, const v1::WorkUnit& unit,
                  std::unique_ptr<WeightedTile> tile) {
    std::unique_lock<std::mutex> lk(mu_);
    // A failure is acknowledged before the next lease: the coordinator's retry and blocklist
    // decisions then see each failure before this worker asks for more of the same job.
    const bool failed = !req.error().empty();
    // The current lease moves into the outbox in one step, so the heartbeat never misses it.
    std::string leaseId = req.lease_id();
    outbox_.push_back(
        {std::move(req), std::move(tile), unit.job_id(), unit.unit(), std::move(leaseId)});
    currentLease_.clear();
    outCv_.notify_all();
    // Bounded: a coordinator that is slow to merge slows the worker down instead of letting
    // rendered results pile up in memory.
    outCv_.wait(lk, [&] { return outbox_.size() <= (failed ? 0 : kOutboxDepth); });
}

void Worker::senderLoop() {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
        outCv_.wait(lk, [&] { return !outbox_.empty() || senderStop_; });
        if (outbox_.empty()) return;
        Outgoing& o = outbox_.front();
        lk.unlock();
        if (o.tile) {
            try {
                o.req.set_tile_exr(encodeTileExr(*o.tile));
            } catch (const std::exception& e) {
                o.req.set_error(fmt::format("cannot encode the tile: {}", e.what()));
                ++metrics_.unitsFailed;
            }
            o.tile.reset();
        }
        sendCompletion(o.req, o.jobId, o.unit);
        lk.lock();
        outbox_.pop_front();
        outCv_.notify_all();
    }
}

}  // namespace tessera::workersvc
