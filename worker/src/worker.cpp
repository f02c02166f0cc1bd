#include "worker.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "host_facts.h"
#include "tessera/build_info.h"
#include "tessera/error.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "tessera/weighted_tile.h"
#include "unit_log.h"

namespace tessera::workersvc {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// CPU seconds of the calling thread: a unit's own cost, while other threads render theirs.
double workerThreadCpuSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + double(ts.tv_nsec) * 1e-9;
}

// Units faster than this are queued ahead (one more per render thread): a lease's round
// trip is then a noticeable share of a unit. Slower ones are not, so that a job's last units
// are not held by one worker while another idles.
constexpr double kFastUnitSeconds = 0.5;
// Leases held at most, well within what one heartbeat may renew.
constexpr size_t kMaxHeldUnits = 512;
// Results of fast units wait up to this long for others to share their call: each call costs
// the coordinator a round trip and a journal sync, more than merging a small tile does. At
// most about 20 calls a second per worker then; a job's last results go at once (batchDue).
constexpr std::chrono::milliseconds kBatchLinger{50};
// Tile bytes one call carries at most, well within the message limit.
constexpr size_t kMaxBatchBytes = size_t(16) << 20;

}  // namespace

Worker::Worker(WorkerOptions opts) : opts_(std::move(opts)), blobs_(opts_.cacheDir / "blobs") {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
    args.SetMaxSendMessageSize(farm::kMaxMessageBytes);
    // Reconnect quickly once the coordinator is back; our own loop adds the backoff.
    args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
    channel_ = farm::makeChannel(opts_.coordinator, opts_.security, args);
    stub_ = v1::WorkerService::NewStub(channel_);
    threads_ =
        std::max(1, opts_.threads > 0 ? opts_.threads : int(std::thread::hardware_concurrency()));
    metrics_.threads = threads_;
    senders_ = std::min(threads_, 4);
    metrics_.blobCacheBytes = blobs_.totalBytes();
    char host[256] = {0};
    gethostname(host, sizeof(host) - 1);
    host_ = host;
    installUnitLogSink();
}

Worker::~Worker() = default;

void Worker::stop() {
    stop_ = true;
    std::lock_guard<std::mutex> g(mu_);
    if (pollCtx_) pollCtx_->TryCancel();
    cv_.notify_all();
    workCv_.notify_all();
    fetchCv_.notify_all();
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
        req.set_threads(threads_);
        const HostFacts host = gatherHostFacts(opts_.embreeIsa);
        req.set_memory_bytes(host.memoryBytes);
        req.set_version(fullVersion());
        req.set_host_name(host.hostName);
        req.set_cpu_model(host.cpuModel);
        req.set_cores(host.cores);
        req.set_isa(host.embreeIsa);
        req.set_load(loadAverage());
        for (const std::string& t : opts_.tags) req.add_tags(t);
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
            maxResults_ = std::max(1u, rep.max_results_per_call());
            beatInResults_ = rep.heartbeat_in_results();
            lastBeat_ = Clock::now();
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

bool Worker::fast() const {
    return recentUnitSeconds_ >= 0 && recentUnitSeconds_ < kFastUnitSeconds;
}

size_t Worker::target() const {
    if (!fast()) return size_t(threads_);
    // Enough for the round trip, and for the units rendered while results wait to be sent
    // together.
    size_t perThread = 2;
    if (batchSize() > 1)
        perThread += size_t(std::ceil(std::chrono::duration<double>(kBatchLinger).count() /
                                      std::max(recentUnitSeconds_, 1e-3)));
    return std::min(kMaxHeldUnits, size_t(threads_) * perThread);
}

size_t Worker::batchSize() const {
    if (!fast() || maxResults_ <= 1) return 1;
    // The results the render threads finish within one linger: below two, waiting for
    // company only delays each result.
    const double perLinger = double(threads_) *
                             std::chrono::duration<double>(kBatchLinger).count() /
                             std::max(recentUnitSeconds_, 1e-4);
    if (perLinger < 2) return 1;
    return std::min<size_t>(maxResults_, size_t(std::ceil(perLinger)));
}

bool Worker::batchDue(const Outgoing& oldest, size_t unsent) const {
    return unsent >= batchSize() || stop_ || oldest.failed || held() == 0 ||
           Clock::now() >= oldest.queued + kBatchLinger;
}

uint32_t Worker::wanted() const {
    const size_t have = held() + asking_;
    return have >= target() ? 0 : uint32_t(target() - have);
}

bool Worker::leaseLoopAsks() const {
    return wanted() > 0 && (outbox_.empty() || (ready_.empty() && idle_ > 0));
}

void Worker::take(const v1::LeaseWorkReply& rep) {
    if (!rep.has_work()) return;
    auto queue = [&](const std::string& lease, const v1::WorkUnit& u) {
        spdlog::debug("worker={} job={} unit={} lease={} event=leased", workerId_, u.job_id(),
                      u.unit(), lease);
        // A job's units render in unit order (pass-major), whichever reply brought them: a
        // LeaseWork and a CompleteWork reply may arrive in the other order than the
        // coordinator leased them in, and a retried unit belongs to an earlier pass.
        auto at = std::find_if(ready_.begin(), ready_.end(), [&](const Held& q) {
            return q.unit.job_id() == u.job_id() && q.unit.unit() > u.unit();
        });
        ready_.insert(at, {lease, u, replies_});
    };
    ++replies_;
    queue(rep.lease_id(), rep.unit());
    for (const v1::LeasedUnit& m : rep.more()) queue(m.lease_id(), m.unit());
    workCv_.notify_all();
}

void Worker::dropQueued(const char* why) {
    if (ready_.empty()) return;
    spdlog::warn("worker={} event=queued-units-dropped count={} reason={}", workerId_,
                 ready_.size(), why);
    ready_.clear();
    fetchCv_.notify_all();
}

v1::HeartbeatRequest Worker::beat(const std::set<std::string>& except) const {
    v1::HeartbeatRequest req;
    req.set_worker_id(workerId_);
    req.set_load(loadAverage());
    auto add = [&](const std::string& id) {
        if (!except.count(id)) req.add_lease_ids(id);
    };
    for (const Held& h : ready_) add(h.leaseId);
    for (const auto& [l, job] : rendering_) add(l);
    for (const Outgoing& o : outbox_) add(o.leaseId);
    return req;
}

void Worker::heartbeatLoop() {
    std::unique_lock<std::mutex> lk(mu_);
    auto due = Clock::now() + heartbeatInterval_;
    while (!senderStop_) {
        // A result that carried the heartbeat moves the next one on by as much.
        const auto next = std::max(due, lastBeat_ + heartbeatInterval_);
        hbCv_.wait_until(lk, next);
        if (senderStop_) break;
        if (Clock::now() < std::max(due, lastBeat_ + heartbeatInterval_)) continue;
        due = Clock::now() + heartbeatInterval_;
        // An idle worker beats too: its load stays current in `tessera workers`.
        if (workerId_.empty()) continue;
        const v1::HeartbeatRequest req = beat({});
        const auto sent = Clock::now();
        ++metrics_.heartbeatCalls;
        spdlog::debug("worker={} event=heartbeat-sent leases={}", workerId_, req.lease_ids_size());
        lk.unlock();
        v1::HeartbeatReply rep;
        grpc::ClientContext ctx;
        ctx.set_deadline(after(std::chrono::seconds(2)));
        grpc::Status s = stub_->Heartbeat(&ctx, req, &rep);
        lk.lock();
        if (!s.ok()) {
            spdlog::warn("worker={} event=heartbeat-failed error=\"{}\"", workerId_,
                         s.error_message());
            if (s.error_code() == grpc::StatusCode::NOT_FOUND) dropQueued("worker-forgotten");
            continue;
        }
        lastBeat_ = std::max(lastBeat_, sent);
        revoked(rep);
    }
}

void Worker::revoked(const v1::HeartbeatReply& rep) {
    for (const std::string& id : rep.revoked_lease_ids()) {
        // Not started yet: not worth rendering. Being rendered: its result is still sent
        // (the coordinator decides what is merged, and counts what it drops).
        auto q = std::find_if(ready_.begin(), ready_.end(),
                              [&](const Held& h) { return h.leaseId == id; });
        if (q != ready_.end()) {
            spdlog::warn("worker={} lease={} event=lease-revoked dropped", workerId_, id);
            ready_.erase(q);
            fetchCv_.notify_all();
        } else if (rendering_.count(id) && revokedSeen_.insert(id).second) {
            spdlog::warn("worker={} lease={} event=lease-revoked", workerId_, id);
        }
    }
}

int Worker::run() {
    std::thread hb([this] { heartbeatLoop(); });
    std::vector<std::thread> senders;
    for (int i = 0; i < senders_; ++i) senders.emplace_back([this] { senderLoop(); });
    std::vector<std::thread> renderers;
    for (int i = 0; i < threads_; ++i) renderers.emplace_back([this] { renderLoop(); });
    auto backoff = std::chrono::milliseconds(100);
    while (!stop_) {
        if (workerId_.empty() && !registerWithBackoff()) break;
        v1::LeaseWorkRequest req;
        v1::LeaseWorkReply rep;
        grpc::ClientContext ctx;
        uint32_t want = 0;
        {
            std::unique_lock<std::mutex> lk(mu_);
            fetchCv_.wait(lk, [&] { return stop_ || leaseLoopAsks(); });
            if (stop_) break;
            want = wanted();
            asking_ += want;
            req.set_worker_id(workerId_);
            pollCtx_ = &ctx;
        }
        req.set_wait_ms(uint32_t(opts_.pollWait.count()));
        req.set_max_units(want);
        ctx.set_deadline(after(opts_.pollWait + std::chrono::seconds(5)));
        grpc::Status s = stub_->LeaseWork(&ctx, req, &rep);
        {
            std::lock_guard<std::mutex> g(mu_);
            pollCtx_ = nullptr;
            asking_ -= want;
            // Units that arrive with a stop are not started: deregistering gives them back.
            if (s.ok()) take(rep);
        }
        if (stop_) break;
        if (s.error_code() == grpc::StatusCode::NOT_FOUND) {
            spdlog::warn("worker={} event=forgotten error=\"{}\"", workerId_, s.error_message());
            std::lock_guard<std::mutex> g(mu_);
            dropQueued("worker-forgotten");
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
    }
    {
        std::lock_guard<std::mutex> g(mu_);
        stop_ = true;
        workCv_.notify_all();
    }
    // What is being rendered is not lost to a stop: the threads finish their units, and the
    // sender delivers the outbox.
    for (std::thread& t : renderers) t.join();
    {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.notify_all();
        outCv_.wait(lk, [&] { return outbox_.empty(); });
        senderStop_ = true;
        outCv_.notify_all();
        hbCv_.notify_all();
    }
    for (std::thread& t : senders) t.join();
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

std::vector<Worker::Fate> Worker::sendCompletion(const v1::CompleteWorkRequest& req,
                                                 v1::CompleteWorkReply* rep) {
    const size_t n = 1 + size_t(req.more_results_size());
    auto leaseOf = [&](size_t i) -> const std::string& {
        return i == 0 ? req.lease_id() : req.more_results(int(i) - 1).lease_id();
    };
    std::vector<Fate> fate(n, Fate::Lost);
    std::vector<bool> open(n, true);
    auto backoff = std::chrono::milliseconds(100);
    for (int attempt = 0; attempt < 8; ++attempt) {
        *rep = v1::CompleteWorkReply();
        grpc::ClientContext ctx;
        ctx.set_deadline(after(std::chrono::seconds(30)));
        grpc::Status s = stub_->CompleteWork(&ctx, req, rep);
        bool retry = !s.ok();
        if (!s.ok()) {
            if (s.error_code() == grpc::StatusCode::NOT_FOUND && n == 1) {
                fate[0] = Fate::NotTaken;
                return fate;
            }
            spdlog::warn("worker={} lease={} results={} event=complete-failed error=\"{}\"",
                         workerId_, req.lease_id(), n, s.error_message());
        }
        for (size_t i = 0; s.ok() && i < n; ++i) {
            if (!open[i]) continue;
            // One result: the call's status was its own. Several: each has its outcome.
            int code = 0;
            bool merged = rep->merged();
            std::string note = rep->note();
            if (n > 1) {
                if (i >= size_t(rep->outcomes_size())) {
                    code = int(grpc::StatusCode::NOT_FOUND);
                    note = "the coordinator's reply has no outcome for it";
                } else {
                    const v1::UnitOutcome& o = rep->outcomes(int(i));
                    code = o.code();
                    merged = o.merged();
                    note = o.note();
                }
            }
            if (code == int(grpc::StatusCode::UNAVAILABLE)) {
                retry = true;
                spdlog::warn("worker={} lease={} event=complete-failed error=\"{}\"", workerId_,
                             leaseOf(i), note);
                continue;
            }
            open[i] = false;
            if (code == 0) {
                fate[i] = Fate::Taken;
                spdlog::log(merged ? spdlog::level::debug : spdlog::level::info,
                            "worker={} lease={} event=completed merged={} note=\"{}\"", workerId_,
                            leaseOf(i), merged, note);
            } else if (code == int(grpc::StatusCode::NOT_FOUND)) {
                fate[i] = Fate::NotTaken;
            } else {
                spdlog::warn("worker={} lease={} event=result-refused code={} error=\"{}\"",
                             workerId_, leaseOf(i), code, note);
            }
        }
        if (!retry) return fate;
        // Waiting out a stop would lose the units anyway: retry even while stopping. Results
        // already taken are sent again harmlessly (the coordinator answers "already
        // completed").
        std::this_thread::sleep_for(backoff);
        backoff = std::min(backoff * 2, std::chrono::milliseconds(3000));
    }
    for (size_t i = 0; i < n; ++i)
        if (open[i]) spdlog::warn("worker={} lease={} event=result-lost", workerId_, leaseOf(i));
    return fate;
}

bool Worker::startable(const Held& h) const {
    if (!probation_.count(h.unit.job_id())) return true;
    for (const auto& [lease, job] : rendering_)
        if (job == h.unit.job_id()) return false;
    return true;
}

void Worker::renderLoop() {
    for (;;) {
        Held h;
        {
            std::unique_lock<std::mutex> lk(mu_);
            ++idle_;
            fetchCv_.notify_all();
            auto next = ready_.end();
            workCv_.wait(lk, [&] {
                next = std::find_if(ready_.begin(), ready_.end(),
                                    [&](const Held& q) { return startable(q); });
                return stop_ || next != ready_.end();
            });
            --idle_;
            if (stop_) return;
            h = std::move(*next);
            ready_.erase(next);
            rendering_[h.leaseId] = h.unit.job_id();
            metrics_.busyThreads = int(rendering_.size());
        }
        renderUnit(h);
    }
}

void Worker::renderUnit(const Held& h) {
    const v1::WorkUnit& u = h.unit;
    v1::CompleteWorkRequest req;
    {
        std::lock_guard<std::mutex> g(mu_);
        req.set_worker_id(workerId_);
    }
    req.set_lease_id(h.leaseId);
    bool rendered = false;
    auto t0 = Clock::now();
    // This thread's CPU time (rendering and encoding the unit): the job's convergence log
    // sums these.
    const double cpu0 = workerThreadCpuSeconds();
    UnitLog log;
    log.info(
        "worker {} on host {}, {} render threads; unit {} (tile {}, pass {}, samples "
        "{}-{})",
        opts_.name, host_, threads_, u.unit(), u.tile_index(), u.pass(), u.sample_begin(),
        u.sample_end());
    try {
        // What this thread logs at warn or above while preparing and rendering goes into the
        // unit's log too.
        UnitLogScope scope(log);
        if (opts_.unitDelay.count() > 0) std::this_thread::sleep_for(opts_.unitDelay);
        std::shared_ptr<Scene> scene = prepareScene(u);
        const GuidedUnit guided = prepareGuide(u, *scene);
        Rect tile = farm::fromProto(u.tile());
        auto out = std::make_unique<WeightedTile>();
        auto r0 = Clock::now();
        // What renderLocal renders for the tile, on one thread: the same numbers for any
        // split of the image into units (samples are keyed by seed, pixel and sample index).
        std::unique_ptr<Sampler> sampler = scene->sampler()->clone();
        {
            const std::unique_ptr<ThreadTraining> bound = guided.bind();
            renderTile(*scene, tile, SampleRange{u.sample_begin(), u.sample_end()},
                       guided.seed(u.seed()), *sampler, *out);
        }
        metrics_.renderMicros += uint64_t(
            std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - r0).count());
        ++metrics_.unitsDone;
        metrics_.samples += uint64_t(tile.area()) * (u.sample_end() - u.sample_begin());
        metrics_.invalidSamples += out->invalidSamples;
        const double renderSeconds = std::chrono::duration<double>(Clock::now() - r0).count();
        log.info("rendered {}x{} pixels at {} samples in {:.3f} s (CPU {:.3f} s)", tile.width(),
                 tile.height(), u.sample_end() - u.sample_begin(), renderSeconds,
                 workerThreadCpuSeconds() - cpu0);
        if (out->invalidSamples > 0)
            log.warn("{} invalid samples (NaN, infinite or negative radiance) dropped",
                     out->invalidSamples);
        packResult(guided, u, *out, renderSeconds, log, req);
        rendered = true;
    } catch (const TransientError& e) {
        spdlog::warn("worker={} job={} unit={} lease={} event=unit-abandoned error=\"{}\"",
                     workerId_, u.job_id(), u.unit(), h.leaseId, e.what());
        ++metrics_.unitsAbandoned;
        std::lock_guard<std::mutex> g(mu_);
        rendering_.erase(h.leaseId);
        revokedSeen_.erase(h.leaseId);
        metrics_.busyThreads = int(rendering_.size());
        fetchCv_.notify_all();
        workCv_.notify_all();
        return;
    } catch (const std::exception& e) {
        spdlog::warn("worker={} job={} unit={} event=unit-failed error=\"{}\"", workerId_,
                     u.job_id(), u.unit(), e.what());
        req.set_error(e.what());
        log.error("the unit failed: {}", e.what());
        ++metrics_.unitsFailed;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    req.set_render_seconds(seconds);
    req.set_cpu_seconds(std::max(0.0, workerThreadCpuSeconds() - cpu0));
    log.info("{} in {:.3f} s (CPU {:.3f} s)", rendered ? "done" : "failed", seconds,
             req.cpu_seconds());
    req.set_unit_log(log.text());
    if (rendered) {
        std::lock_guard<std::mutex> g(mu_);
        recentUnitSeconds_ =
            recentUnitSeconds_ < 0 ? seconds : 0.7 * recentUnitSeconds_ + 0.3 * seconds;
    }
    // Sent even when the lease was revoked meanwhile: the coordinator is the one that
    // decides what is merged, and counts what it drops.
    post(std::move(req), h);
}

void Worker::packResult(const GuidedUnit& guided, const v1::WorkUnit& u, const WeightedTile& out,
                        double renderSeconds, UnitLog& log, v1::CompleteWorkRequest& req) {
    if (guided.training) {
        // A training unit's pixels shape the guide only: what it sends is what its paths
        // recorded.
        const Rect tile = farm::fromProto(u.tile());
        req.set_guide_stats(guided.stats->bytes(
            u.guide().iteration(), uint64_t(tile.area()) * (u.sample_end() - u.sample_begin())));
        log.info("guide statistics: {} bytes", req.guide_stats().size());
        return;
    }
    // Here rather than in the sender: each render thread compresses its own tiles, so the one
    // sender never becomes the bottleneck of many threads.
    try {
        auto e0 = Clock::now();
        req.set_tile_exr(encodeTileExr(out, tileCompressionFor(renderSeconds, out.pixelCount())));
        log.info("encoded the tile in {:.3f} s ({} bytes)",
                 std::chrono::duration<double>(Clock::now() - e0).count(), req.tile_exr().size());
    } catch (const std::exception& e) {
        throw Error(fmt::format("cannot encode the tile: {}", e.what()));
    }
}

void Worker::post(v1::CompleteWorkRequest req, const Held& h) {
    const v1::WorkUnit& unit = h.unit;
    std::unique_lock<std::mutex> lk(mu_);
    // A failure is acknowledged before this thread takes another unit: the coordinator's
    // retry and blocklist decisions then see each failure before the worker renders more.
    const bool failed = !req.error().empty();
    if (failed) {
        auto f = failureAcked_.find(unit.job_id());
        if (f != failureAcked_.end() && h.reply <= f->second) {
            spdlog::info(
                "worker={} job={} unit={} lease={} event=unit-given-back reason=\"a "
                "failure of its job was reported first\"",
                workerId_, unit.job_id(), unit.unit(), h.leaseId);
            rendering_.erase(h.leaseId);
            revokedSeen_.erase(h.leaseId);
            metrics_.busyThreads = int(rendering_.size());
            toRelease_.push_back(h.leaseId);
            fetchCv_.notify_all();
            workCv_.notify_all();
            return;
        }
        if (failureAcked_.size() > 1000) failureAcked_.clear();  // jobs come and go
        failureAcked_[unit.job_id()] = UINT64_MAX;
        if (probation_.size() > 1000) probation_.clear();
        probation_.insert(unit.job_id());
        // The job's queued units would most likely fail the same way (its scene does not
        // load): given back with the failure, so that they count as no attempt, and nothing
        // is queued ahead until units render again.
        for (auto it = ready_.begin(); it != ready_.end();) {
            if (it->unit.job_id() != unit.job_id()) {
                ++it;
                continue;
            }
            req.add_release_lease_ids(it->leaseId);
            it = ready_.erase(it);
        }
        recentUnitSeconds_ = -1;
    } else {
        probation_.erase(unit.job_id());
    }
    // The lease moves from rendering into the outbox in one step, so the heartbeat never
    // misses it.
    std::string leaseId = req.lease_id();
    rendering_.erase(leaseId);
    revokedSeen_.erase(leaseId);
    metrics_.busyThreads = int(rendering_.size());
    workCv_.notify_all();
    outbox_.push_back({std::move(req), unit.job_id(), std::move(leaseId), failed, Clock::now()});
    outCv_.notify_all();
    fetchCv_.notify_all();
    // Bounded: a coordinator that is slow to merge slows the worker down instead of letting
    // rendered results pile up in memory.
    outCv_.wait(
        lk, [&] { return outbox_.size() <= (failed ? 0 : size_t(threads_) + 2 * batchSize()); });
}

void Worker::senderLoop() {
    std::unique_lock<std::mutex> lk(mu_);
    auto unsent = [&] {
        return size_t(std::count_if(outbox_.begin(), outbox_.end(),
                                    [](const Outgoing& q) { return !q.sending; }));
    };
    auto oldest = [&] {
        return std::find_if(outbox_.begin(), outbox_.end(),
                            [](const Outgoing& q) { return !q.sending; });
    };
    for (;;) {
        outCv_.wait(lk, [&] { return oldest() != outbox_.end() || senderStop_; });
        if (oldest() == outbox_.end()) return;
        // Fast units: the results of a few of them share one call.
        while (oldest() != outbox_.end() && !batchDue(*oldest(), unsent()))
            outCv_.wait_until(lk, oldest()->queued + kBatchLinger);
        std::vector<std::list<Outgoing>::iterator> batch;
        size_t bytes = 0;
        for (auto it = outbox_.begin(); it != outbox_.end() && batch.size() < batchSize(); ++it) {
            if (it->sending) continue;
            const size_t size = it->req.tile_exr().size() + it->req.guide_stats().size();
            if (!batch.empty() && bytes + size > kMaxBatchBytes) break;
            it->sending = true;
            bytes += size;
            batch.push_back(it);
        }
        if (batch.empty()) continue;  // another sender took them
        // The next units come back with the reply: no LeaseWork call of their own.
        const uint32_t want = stop_ ? 0 : wanted();
        asking_ += want;
        v1::CompleteWorkRequest req = std::move(batch[0]->req);
        for (std::string& id : toRelease_) req.add_release_lease_ids(std::move(id));
        toRelease_.clear();
        // The results carry the heartbeat of the worker's other leases: a busy worker then
        // makes one call per result, not a heartbeat call besides.
        if (beatInResults_) {
            std::set<std::string> sending;
            for (auto it : batch) sending.insert(it->leaseId);
            *req.mutable_heartbeat() = beat(sending);
        }
        lk.unlock();
        for (size_t k = 1; k < batch.size(); ++k) {
            v1::CompleteWorkRequest& o = batch[k]->req;
            v1::UnitResult* r = req.add_more_results();
            r->set_lease_id(o.lease_id());
            if (o.has_tile_exr())
                r->set_tile_exr(std::move(*o.mutable_tile_exr()));
            else if (o.has_guide_stats())
                r->set_guide_stats(std::move(*o.mutable_guide_stats()));
            else if (o.has_error())
                r->set_error(o.error());
            r->set_render_seconds(o.render_seconds());
            r->set_cpu_seconds(o.cpu_seconds());
            r->set_unit_log(std::move(*o.mutable_unit_log()));
            for (const std::string& id : o.release_lease_ids()) req.add_release_lease_ids(id);
        }
        req.set_want_units(want);
        const auto sentAt = Clock::now();
        v1::CompleteWorkReply rep;
        spdlog::debug("worker={} event=results-sent results={} bytes={} want={}", workerId_,
                      batch.size(), bytes, want);
        const std::vector<Fate> fate = sendCompletion(req, &rep);
        ++metrics_.resultCalls;
        lk.lock();
        asking_ -= want;
        if (rep.has_heartbeat()) {  // the last attempt was answered: its heartbeat counted
            lastBeat_ = std::max(lastBeat_, sentAt);
            revoked(rep.heartbeat());
        }
        for (auto it : batch)
            if (it->failed) failureAcked_[it->jobId] = replies_;
        if (std::find(fate.begin(), fate.end(), Fate::NotTaken) != fate.end())
            dropQueued("result-not-taken");
        else
            take(rep.next());
        for (auto it : batch) outbox_.erase(it);
        outCv_.notify_all();
        fetchCv_.notify_all();
    }
}

}  // namespace tessera::workersvc
