#include "coordinator.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <fstream>
#include <random>
#include <sstream>

#include "tessera/error.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

namespace {

// A manifest path must stay inside the job's folder when a worker materialises it.
bool safeRelativePath(const std::string& p) {
    if (p.empty() || p.front() == '/' || p.find('\\') != std::string::npos) return false;
    fs::path path(p);
    for (const auto& part : path)
        if (part == ".." || part == "." || part.empty()) return false;
    return true;
}

std::string readWhole(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    if (!in) throwError("cannot read {}", p.string());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
}

}  // namespace

Coordinator::Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store)
    : opts_(std::move(opts)), store_(std::move(store)), blobs_(opts_.stateDir / "blobs"),
      resultsDir_(opts_.stateDir / "results"), tmpDir_(opts_.stateDir / "tmp"),
      jobsDir_(opts_.stateDir / "jobs") {
    fs::create_directories(resultsDir_);
    fs::create_directories(tmpDir_);
    fs::create_directories(jobsDir_);
    std::random_device rd;
    instance_ = fmt::format("{:04x}", rd() & 0xffff);
    recover();
    checkpointer_ = std::thread([this] {
        std::unique_lock<std::mutex> lk(mu_);
        while (!stopping_) {
            stopCv_.wait_for(lk, std::chrono::milliseconds(500));
            if (stopping_) break;
            lk.unlock();
            try {
                checkpointDue(false);
            } catch (const std::exception& e) {
                spdlog::error("event=checkpoint-failed error=\"{}\"", e.what());
            }
            lk.lock();
        }
    });
    reaper_ = std::thread([this] {
        auto period = std::max(std::chrono::milliseconds(20), opts_.leaseTtl / 10);
        std::unique_lock<std::mutex> lk(mu_);
        while (!stopping_) {
            workCv_.wait_for(lk, period);
            if (stopping_) break;
            lk.unlock();
            expireLeases();
            lk.lock();
        }
    });
}

Coordinator::~Coordinator() {
    shutdown();
    if (reaper_.joinable()) reaper_.join();
    if (checkpointer_.joinable()) checkpointer_.join();
}

void Coordinator::shutdown() {
    std::lock_guard<std::mutex> g(mu_);
    stopping_ = true;
    workCv_.notify_all();
    eventCv_.notify_all();
    stopCv_.notify_all();
}

Coordinator::Job* Coordinator::findJob(const std::string& id) {
    auto it = jobs_.find(id);
    return it == jobs_.end() ? nullptr : it->second.get();
}

Status Coordinator::submit(const v1::JobSpec& specIn, std::string* jobId,
                           const std::string& client) {
    v1::JobSpec spec = specIn;
    const Limits& lim = opts_.limits;
    if (spec.width() <= 0 || spec.height() <= 0)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("bad image size {}x{}", spec.width(), spec.height()));
    if (spec.width() > lim.maxResolution || spec.height() > lim.maxResolution)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("the image is {}x{}; this coordinator renders at most {} pixels "
                                  "per side (--max-resolution)",
                                  spec.width(), spec.height(), lim.maxResolution));
    if (spec.spp() == 0) return Status(StatusCode::INVALID_ARGUMENT, "spp must be positive");
    if (spec.spp() > lim.maxSpp)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("{} samples per pixel asked; the limit is {} (--max-spp)",
                                  spec.spp(), lim.maxSpp));
    if (!(spec.target_error() >= 0) || !std::isfinite(spec.target_error()))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("the target error must be a positive number, not {}",
                                  spec.target_error()));
    if (spec.tile_size() < 0) return Status(StatusCode::INVALID_ARGUMENT, "bad tile size");
    if (spec.tile_size() == 0) spec.set_tile_size(32);
    if (spec.pass_spp() > spec.spp()) spec.set_pass_spp(spec.spp());
    bool sized = false;
    if (spec.pass_spp() == 0 && spec.target_error() == 0 && opts_.unitSeconds > 0) {
        const uint64_t side = uint64_t(spec.tile_size());
        const uint64_t tiles = ((uint64_t(spec.width()) + side - 1) / side) *
                               ((uint64_t(spec.height()) + side - 1) / side);
        std::lock_guard<std::mutex> g(mu_);
        double rate = 0;
        for (const std::string& key : {rateKey(spec), std::string()})
            if (auto r = unitRates_.find(key); r != unitRates_.end() && r->second.seconds > 0) {
                rate = r->second.samples / r->second.seconds;
                break;
            }
        uint32_t online = 0;
        for (auto& [id, w] : workers_) online += isOnline(w) ? 1 : 0;
        if (rate > 0) {
            spec.set_pass_spp(passSppForUnitTime(spec.spp(), side * side, tiles, rate,
                                                 opts_.unitSeconds, online));
            sized = true;
        }
    }
    if (!spec.has_manifest() || !spec.manifest().has_scene())
        return Status(StatusCode::INVALID_ARGUMENT, "the job has no scene");
    std::vector<const v1::SceneFile*> files{&spec.manifest().scene()};
    for (const auto& f : spec.manifest().files()) files.push_back(&f);
    if (files.size() > lim.maxFilesPerJob)
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("the job has {} files; the limit is {} (--max-files-per-job)",
                                  files.size(), lim.maxFilesPerJob));
    uint64_t jobBytes = 0;
    for (const v1::SceneFile* f : files) jobBytes += f->digest().size_bytes();
    if (jobBytes > lim.maxJobBytes)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("the job's files hold {} bytes; the limit is {} (--max-job-bytes)",
                                  jobBytes, lim.maxJobBytes));
    std::set<std::string> paths;
    for (const v1::SceneFile* f : files) {
        if (!safeRelativePath(f->path()))
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("scene file path '{}' is not a plain relative path inside "
                                      "the scene's folder",
                                      f->path()));
        if (!paths.insert(f->path()).second)
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("scene file '{}' is listed twice", f->path()));
        Digest d = farm::fromProto(f->digest());
        if (!isValidSha256Hex(d.sha256))
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("'{}' has a malformed digest", f->path()));
        if (!blobs_.has(d))
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("blob {} ('{}') has not been uploaded", d.str(), f->path()));
    }

    auto job = std::make_unique<Job>();
    if (spec.name().empty()) spec.set_name(fs::path(spec.manifest().scene().path()).filename());
    job->rec.spec = std::move(spec);
    try {
        setupUnits(*job, opts_.maxUnitsPerJob);
    } catch (const Error& e) {
        return Status(StatusCode::INVALID_ARGUMENT, e.what());
    }
    const uint32_t nTiles = uint32_t(job->tiles.size());
    uint32_t initialPasses = job->adaptive ? job->minPasses : uint32_t(job->passes.size());
    for (uint32_t u = 0; u < initialPasses * nTiles; ++u) job->pending.insert({0.0, u});
    if (job->adaptive) job->tileScheduled.assign(nTiles, initialPasses);

    std::lock_guard<std::mutex> g(mu_);
    uint32_t active = 0;
    for (auto& [id, other] : jobs_)
        active += other->rec.client == client && !farm::isTerminal(other->rec.state);
    if (active >= lim.maxActiveJobsPerClient)
        return Status(StatusCode::RESOURCE_EXHAUSTED,
                      fmt::format("{} jobs of this client are queued or running; the limit is {} "
                                  "(--max-jobs-per-client): wait for one to finish",
                                  active, lim.maxActiveJobsPerClient));
    job->rec.client = client;
    job->order = nextJob_++;
    job->rec.seq = job->order;
    job->rec.id = fmt::format("job-{}-{}", instance_, job->order);
    job->rec.submittedUnix = farm::nowUnix();
    *jobId = job->rec.id;
    try {
        job->journal = std::make_shared<Journal>(jobDir(job->rec.id), opts_.fsync);
    } catch (const Error& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    Job& j = *job;
    jobs_[j.rec.id] = std::move(job);
    spdlog::info("job={} event=submitted name={} size={}x{} spp={} tiles={} passes={} "
                 "pass_spp={}{} priority={}",
                 j.rec.id, j.rec.spec.name(), j.rec.spec.width(), j.rec.spec.height(),
                 j.rec.spec.spp(), j.tiles.size(), j.passes.size(),
                 j.passes.empty() ? 0 : j.passes[0].count(), sized ? " (sized to --unit-seconds)" : "",
                 j.rec.spec.priority());
    setState(j, v1::JOB_STATE_QUEUED, "submitted");
    workCv_.notify_all();
    return Status::OK;
}

void Coordinator::setupUnits(Job& j, uint64_t maxUnits) {
    const v1::JobSpec& spec = j.rec.spec;
    // Counted before anything is allocated: a huge image in 1-pixel tiles is refused here.
    if (spec.tile_size() <= 0) throwError("bad tile size {}", spec.tile_size());
    auto per = [&](int64_t n) { return uint64_t((n + spec.tile_size() - 1) / spec.tile_size()); };
    uint64_t tileCount = per(spec.width()) * per(spec.height());
    if (tileCount > maxUnits)
        throwError("the job would have {} tiles (limit {} units): use larger tiles", tileCount,
                   maxUnits);
    j.passes = makePasses(spec.spp(), spec.pass_spp());
    uint64_t nUnits = tileCount * j.passes.size();
    if (nUnits > maxUnits)
        throwError("the job would have {} units (limit {}): use larger tiles or passes", nUnits,
                   maxUnits);
    j.tiles = makeTiles(spec.width(), spec.height(), spec.tile_size());
    j.units.assign(nUnits, Unit{});
    j.passDone.assign(j.passes.size(), 0);
    j.estimator.reset(spec.width(), spec.height());
    const auto nTiles = uint32_t(j.tiles.size()), nPasses = uint32_t(j.passes.size());
    j.adaptive = spec.target_error() > 0;
    // Below two passes a tile has no error estimate; four make it trustworthy (the estimate
    // is validated from four passes on, see tests/convergence).
    j.minPasses = std::min(nPasses, spec.min_passes() ? std::max(2u, spec.min_passes()) : 4u);
    if (j.adaptive) {
        j.tileScheduled.assign(nTiles, 0);
        j.tileMerged.assign(nTiles, 0);
        j.tileError.assign(nTiles, INFINITY);
    }
}

void Coordinator::fillInfo(const Job& j, v1::JobInfo* o) const {
    const auto& s = j.rec.spec;
    o->set_job_id(j.rec.id);
    o->set_name(s.name());
    o->set_state(j.rec.state);
    o->set_priority(s.priority());
    o->set_width(s.width());
    o->set_height(s.height());
    o->set_spp(s.spp());
    o->set_seed(s.seed());
    o->set_tile_size(s.tile_size());
    o->set_tiles(uint32_t(j.tiles.size()));
    o->set_passes(uint32_t(j.passes.size()));
    o->set_units_total(uint32_t(j.units.size()));
    o->set_units_done(j.done);
    o->set_units_leased(j.leased);
    o->set_passes_done(j.passesDone);
    o->set_spp_reached(j.passesDone ? j.passes[j.passesDone - 1].end : 0);
    o->set_error(j.rec.error);
    o->set_duplicates_dropped(j.rec.duplicates);
    o->set_failed_attempts(j.rec.failedAttempts);
    // A finished job's buffer is gone: its record keeps the totals.
    const bool buffer = acc(j).width() > 0;
    o->set_invalid_samples(buffer ? acc(j).invalidSamples() : j.rec.invalidSamples);
    o->set_error_estimate(j.errorEstimate);
    o->set_target_error(s.target_error());
    o->set_samples_total(buffer ? acc(j).totalSamples() : j.rec.samplesTotal);
    uint64_t sppMax = j.passesDone ? j.passes[j.passesDone - 1].end : 0;
    for (uint32_t m : j.tileMerged) sppMax = std::max(sppMax, m ? j.passes[m - 1].end : 0);
    o->set_spp_max_reached(sppMax);
    o->set_submitted_unix(j.rec.submittedUnix);
    o->set_started_unix(j.rec.startedUnix);
    o->set_finished_unix(j.rec.finishedUnix);
    double secs = j.renderSeconds;
    if (j.rec.state == v1::JOB_STATE_RUNNING)
        secs = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    o->set_render_seconds(secs);
    o->set_integrator_name(s.integrator_name());
}

void Coordinator::pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                            const std::string& worker, int unit) {
    v1::WatchJobReply e;
    e.set_sequence(j.events.size() + 1);
    e.set_kind(kind);
    e.set_state(j.rec.state);
    if (unit >= 0) {
        e.set_pass(uint32_t(unit) / uint32_t(j.tiles.size()));
        e.set_tile(uint32_t(unit) % uint32_t(j.tiles.size()));
    }
    e.set_units_done(j.done);
    e.set_units_total(uint32_t(j.units.size()));
    e.set_spp_reached(j.passesDone ? j.passes[j.passesDone - 1].end : 0);
    e.set_error_estimate(j.errorEstimate);
    e.set_message(message);
    e.set_time_unix(farm::nowUnix());
    e.set_worker(worker);
    j.events.push_back(std::move(e));
    eventCv_.notify_all();
}

void Coordinator::setState(Job& j, v1::JobState s, const std::string& message) {
    if (s == v1::JOB_STATE_RUNNING) {
        j.rec.startedUnix = farm::nowUnix();
        j.startedSteady = Clock::now();
    }
    if (farm::isTerminal(s)) {
        j.rec.finishedUnix = farm::nowUnix();
        if (j.rec.startedUnix > 0)
            j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    }
    j.rec.state = s;
    spdlog::info("job={} event=state state={} {}", j.rec.id, farm::stateName(s), message);
    pushEvent(j, v1::EVENT_KIND_STATE, message);
    persist(j);
    if (farm::isTerminal(s)) {
        // The record above is final: the journal and checkpoint have nothing left to protect.
        j.journal.reset();
        if (!j.checkpointing) {
            std::error_code ec;
            fs::remove_all(jobDir(j.rec.id), ec);
        }
        // A done job is served from its result files; a failed or cancelled one keeps its
        // buffer for `fetch --partial` until the coordinator restarts.
        if (s == v1::JOB_STATE_DONE) j.estimator = ErrorEstimator();
    }
}

void Coordinator::persist(Job& j) {
    if (acc(j).width() > 0) {
        j.rec.invalidSamples = acc(j).invalidSamples();
        j.rec.samplesTotal = acc(j).totalSamples();
    }
    j.rec.errorEstimate = j.errorEstimate;
    if (j.rec.state == v1::JOB_STATE_RUNNING)
        j.rec.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    else if (farm::isTerminal(j.rec.state))
        j.rec.renderSeconds = j.renderSeconds;
    try {
        store_->saveJob(j.rec);
    } catch (const Error& e) {
        // The job goes on in memory; its record is retried at the next save.
        spdlog::error("job={} event=store-failed error=\"{}\"", j.rec.id, e.what());
    }
}

Status Coordinator::getJob(const std::string& id, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    fillInfo(*j, out);
    return Status::OK;
}

std::vector<v1::JobInfo> Coordinator::listJobs() {
    std::lock_guard<std::mutex> g(mu_);
    std::vector<std::pair<uint64_t, v1::JobInfo>> v;
    for (auto& [id, j] : jobs_) {
        v1::JobInfo info;
        fillInfo(*j, &info);
        v.emplace_back(j->order, std::move(info));
    }
    std::sort(v.begin(), v.end(), [](auto& a, auto& b) { return a.first < b.first; });
    std::vector<v1::JobInfo> out;
    for (auto& p : v) out.push_back(std::move(p.second));
    return out;
}

void Coordinator::revokeLeasesOf(Job& j) {
    for (auto it = leases_.begin(); it != leases_.end();) {
        if (it->second.jobId == j.rec.id) {
            j.units[it->second.unit].state = UnitState::Pending;
            spdlog::info("job={} unit={} worker={} lease={} event=revoked", j.rec.id,
                         it->second.unit, it->second.workerId, it->first);
            it = leases_.erase(it);
        } else {
            ++it;
        }
    }
    j.leased = 0;
    j.pending.clear();
}

Status Coordinator::cancel(const std::string& id, v1::JobState* state) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    if (!farm::isTerminal(j->rec.state)) {
        revokeLeasesOf(*j);
        setState(*j, v1::JOB_STATE_CANCELLED, "cancelled by the client");
    }
    *state = j->rec.state;
    return Status::OK;
}

Status Coordinator::waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                               std::vector<v1::WatchJobReply>* out, bool* ended) {
    std::unique_lock<std::mutex> lk(mu_);
    *ended = false;
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    for (;;) {
        if (after < j->events.size()) {
            for (size_t i = after; i < j->events.size(); ++i) out->push_back(j->events[i]);
            *ended = farm::isTerminal(j->rec.state);
            return Status::OK;
        }
        if (farm::isTerminal(j->rec.state)) {
            *ended = true;
            return Status::OK;
        }
        if (stopping_) return Status(StatusCode::UNAVAILABLE, "the coordinator is stopping");
        if (eventCv_.wait_until(lk, until) == std::cv_status::timeout) return Status::OK;
    }
}

Metadata Coordinator::metadata(const Job& j) const {
    const auto& s = j.rec.spec;
    Metadata m{{"tessera.integrator", s.integrator_name()},
            {"tessera.spp", std::to_string(s.spp())},
            {"tessera.seed", std::to_string(s.seed())},
            {"tessera.renderSeconds", fmt::format("{:.3f}", j.renderSeconds)},
            {"tessera.invalidSamples", std::to_string(acc(j).invalidSamples())},
            {"tessera.version", TESSERA_VERSION},
            {"tessera.scene", fs::path(s.manifest().scene().path()).filename().string()},
            {"tessera.job", j.rec.id}};
    if (j.errorEstimate >= 0) m["tessera.estRelMSE"] = fmt::format("{:.6g}", j.errorEstimate);
    if (j.adaptive) m["tessera.targetError"] = fmt::format("{:.6g}", s.target_error());
    return m;
}

Status Coordinator::result(const std::string& id, bool partial, v1::ResultFormat format,
                           std::string* bytes, uint64_t* sppReached, bool* final) {
    Image img;
    Metadata meta;
    {
        std::lock_guard<std::mutex> g(mu_);
        Job* j = findJob(id);
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
        *sppReached = j->passesDone ? j->passes[j->passesDone - 1].end : 0;
        if (j->rec.state == v1::JOB_STATE_DONE) {
            *final = true;
            try {
                *bytes = readWhole(format == v1::RESULT_FORMAT_PNG ? j->rec.resultPng
                                                                   : j->rec.resultExr);
            } catch (const Error& e) {
                return Status(StatusCode::INTERNAL, e.what());
            }
            return Status::OK;
        }
        if (!partial)
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("job {} is {}; ask for the partial image instead", id,
                                      farm::stateName(j->rec.state)));
        *final = false;
        if (acc(*j).width() == 0)
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("job {} is {} and its buffer was not kept across a restart",
                                      id, farm::stateName(j->rec.state)));
        img = image(*j);
        meta = metadata(*j);
        meta["tessera.partial"] = "1";
        meta["tessera.unitsDone"] = std::to_string(j->done);
    }
    try {
        if (format == v1::RESULT_FORMAT_PNG) {
            *bytes = encodePng(img);
        } else {
            static std::atomic<uint64_t> n{0};
            fs::path tmp = tmpDir_ / fmt::format("partial-{}-{}.exr", id, ++n);
            writeExr(tmp.string(), img, meta);
            *bytes = readWhole(tmp);
            fs::remove(tmp);
        }
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

std::vector<v1::WorkerInfo> Coordinator::listWorkers() {
    std::lock_guard<std::mutex> g(mu_);
    std::map<std::string, uint32_t> leases;
    for (auto& [id, l] : leases_) ++leases[l.workerId];
    std::vector<v1::WorkerInfo> out;
    auto offline = std::max(opts_.leaseTtl * 3, std::chrono::milliseconds(10000));
    for (auto& [id, w] : workers_) {
        v1::WorkerInfo i;
        i.set_worker_id(id);
        i.set_name(w.rec.name);
        i.set_threads(w.rec.threads);
        i.set_memory_bytes(w.rec.memoryBytes);
        i.set_version(w.rec.version);
        i.set_online(Clock::now() - w.lastSeen < offline);
        i.set_leases(leases[id]);
        i.set_units_done(w.done);
        i.set_units_failed(w.failed);
        i.set_last_seen_unix(w.lastSeenUnix);
        out.push_back(std::move(i));
    }
    return out;
}

v1::RegisterWorkerReply Coordinator::registerWorker(const v1::RegisterWorkerRequest& req) {
    std::lock_guard<std::mutex> g(mu_);
    Worker w;
    w.rec.id = fmt::format("w-{}-{}", instance_, nextWorker_++);
    w.rec.name = req.name().empty() ? w.rec.id : req.name();
    w.rec.threads = req.threads();
    w.rec.memoryBytes = req.memory_bytes();
    w.rec.version = req.version();
    w.lastSeen = Clock::now();
    w.lastSeenUnix = farm::nowUnix();
    store_->saveWorker(w.rec);
    spdlog::info("worker={} event=registered name={} threads={} version={}", w.rec.id,
                 w.rec.name, w.rec.threads, w.rec.version);
    v1::RegisterWorkerReply r;
    r.set_worker_id(w.rec.id);
    r.set_lease_ttl_ms(uint32_t(opts_.leaseTtl.count()));
    r.set_heartbeat_interval_ms(uint32_t(std::max<int64_t>(10, opts_.leaseTtl.count() / 3)));
    workers_[w.rec.id] = std::move(w);
    return r;
}

bool Coordinator::assign(const std::string& workerId, v1::LeaseWorkReply* out) {
    Job* best = nullptr;
    for (auto& [id, jp] : jobs_) {
        Job& j = *jp;
        if (farm::isTerminal(j.rec.state) || j.pending.empty()) continue;
        auto f = j.rec.workerFailures.find(workerId);
        if (f != j.rec.workerFailures.end() && f->second >= opts_.blocklistAfter) continue;
        if (!best) {
            best = &j;
            continue;
        }
        int pj = j.rec.spec.priority(), pb = best->rec.spec.priority();
        if (pj != pb) {
            if (pj > pb) best = &j;
        } else if (j.served != best->served ? j.served < best->served : j.order < best->order) {
            best = &j;
        }
    }
    if (!best) return false;
    Job& j = *best;
    uint32_t u = j.pending.begin()->second;
    j.pending.erase(j.pending.begin());
    j.units[u].state = UnitState::Leased;
    ++j.leased;
    ++j.served;
    if (j.rec.state == v1::JOB_STATE_QUEUED) setState(j, v1::JOB_STATE_RUNNING, "first unit leased");

    Lease l;
    l.id = fmt::format("l-{}-{}", instance_, nextLease_++);
    l.jobId = j.rec.id;
    l.workerId = workerId;
    l.unit = u;
    l.deadline = Clock::now() + opts_.leaseTtl;
    leaseJob_[l.id] = j.rec.id;

    const uint32_t tileIdx = u % uint32_t(j.tiles.size()), pass = u / uint32_t(j.tiles.size());
    const Rect& t = j.tiles[tileIdx];
    out->set_has_work(true);
    out->set_lease_id(l.id);
    out->set_deadline_unix(farm::nowUnix() + double(opts_.leaseTtl.count()) / 1000.0);
    v1::WorkUnit* wu = out->mutable_unit();
    wu->set_job_id(j.rec.id);
    wu->set_unit(u);
    wu->set_tile_index(tileIdx);
    wu->set_pass(pass);
    wu->mutable_tile()->set_x0(t.x0);
    wu->mutable_tile()->set_y0(t.y0);
    wu->mutable_tile()->set_x1(t.x1);
    wu->mutable_tile()->set_y1(t.y1);
    wu->set_sample_begin(j.passes[pass].begin);
    wu->set_sample_end(j.passes[pass].end);
    wu->set_seed(j.rec.spec.seed());
    *wu->mutable_manifest() = j.rec.spec.manifest();
    wu->set_integrator(j.rec.spec.integrator());
    wu->set_width(j.rec.spec.width());
    wu->set_height(j.rec.spec.height());
    spdlog::debug("job={} unit={} worker={} lease={} event=leased tile={} pass={}", j.rec.id, u,
                  workerId, l.id, tileIdx, pass);
    leases_[l.id] = std::move(l);
    return true;
}

Status Coordinator::lease(const std::string& workerId, std::chrono::milliseconds wait,
                          v1::LeaseWorkReply* out) {
    std::unique_lock<std::mutex> lk(mu_);
    auto until = Clock::now() + std::min(wait, std::chrono::milliseconds(30000));
    for (;;) {
        auto w = workers_.find(workerId);
        if (w == workers_.end())
            return Status(StatusCode::NOT_FOUND,
                          fmt::format("unknown worker '{}': register again", workerId));
        w->second.lastSeen = Clock::now();
        w->second.lastSeenUnix = farm::nowUnix();
        if (assign(workerId, out)) return Status::OK;
        if (stopping_ || workCv_.wait_until(lk, until) == std::cv_status::timeout) {
            out->set_has_work(false);
            return Status::OK;
        }
    }
}

Status Coordinator::heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatReply* out) {
    std::lock_guard<std::mutex> g(mu_);
    auto w = workers_.find(req.worker_id());
    if (w == workers_.end())
        return Status(StatusCode::NOT_FOUND,
                      fmt::format("unknown worker '{}': register again", req.worker_id()));
    w->second.lastSeen = Clock::now();
    w->second.lastSeenUnix = farm::nowUnix();
    for (const std::string& id : req.lease_ids()) {
        auto it = leases_.find(id);
        if (it == leases_.end() || it->second.workerId != req.worker_id())
            out->add_revoked_lease_ids(id);
        else
            it->second.deadline = Clock::now() + opts_.leaseTtl;
    }
    return Status::OK;
}

void Coordinator::expireLeases() {
    std::lock_guard<std::mutex> g(mu_);
    auto now = Clock::now();
    bool any = false;
    for (auto it = leases_.begin(); it != leases_.end();) {
        if (it->second.deadline > now) {
            ++it;
            continue;
        }
        Lease& l = it->second;
        Job* j = findJob(l.jobId);
        if (j && j->units[l.unit].state == UnitState::Leased) {
            j->units[l.unit].state = UnitState::Pending;
            j->pending.insert({j->units[l.unit].key, l.unit});
            --j->leased;
        }
        spdlog::warn("job={} unit={} worker={} lease={} event=lease-expired requeued", l.jobId,
                     l.unit, l.workerId, l.id);
        it = leases_.erase(it);
        any = true;
        ++leaseExpiries_;
    }
    if (any) workCv_.notify_all();
}

void Coordinator::failUnit(Job& j, uint32_t u, const std::string& workerId,
                           const std::string& msg) {
    Unit& unit = j.units[u];
    ++unit.attempts;
    ++j.rec.failedAttempts;
    int wf = ++j.rec.workerFailures[workerId];
    try {
        store_->saveUnitAttempts(j.rec.id, u, unit.attempts);
    } catch (const Error& e) {
        spdlog::error("job={} event=store-failed error=\"{}\"", j.rec.id, e.what());
    }
    if (auto w = workers_.find(workerId); w != workers_.end()) ++w->second.failed;
    const uint32_t tileIdx = u % uint32_t(j.tiles.size()), pass = u / uint32_t(j.tiles.size());
    spdlog::warn("job={} unit={} worker={} event=unit-failed attempt={} error={}", j.rec.id, u,
                 workerId, unit.attempts, msg);
    if (wf == opts_.blocklistAfter)
        spdlog::warn("job={} worker={} event=blocklisted failures={}", j.rec.id, workerId, wf);
    if (unit.attempts >= opts_.maxAttempts) {
        unit.state = UnitState::Pending;
        j.rec.error = fmt::format("unit {} (tile {}, pass {}) failed {} times; last error from "
                                  "worker {}: {}",
                                  u, tileIdx, pass, unit.attempts, workerId, msg);
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
    } else {
        unit.state = UnitState::Pending;
        j.pending.insert({unit.key, u});
        persist(j);
        workCv_.notify_all();
    }
}

Status Coordinator::complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    const std::string& lid = req.lease_id();
    std::string jobId;
    uint32_t unit = 0;
    Rect expected, allowed;  // the unit's tile, and where its border may reach
    {
        std::lock_guard<std::mutex> g(mu_);
        if (auto w = workers_.find(req.worker_id()); w != workers_.end()) {
            w->second.lastSeen = Clock::now();
            w->second.lastSeenUnix = farm::nowUnix();
        }
        auto lj = leaseJob_.find(lid);
        if (lj == leaseJob_.end())
            return Status(StatusCode::NOT_FOUND, fmt::format("unknown lease '{}'", lid));
        if (completedLeases_.count(lid)) {
            out->set_merged(false);
            out->set_note("lease already completed");
            return Status::OK;
        }
        auto it = leases_.find(lid);
        if (it == leases_.end() || it->second.workerId != req.worker_id()) {
            Job* j = findJob(lj->second);
            if (j && req.has_tile_exr()) ++j->rec.duplicates;
            completedLeases_.insert(lid);
            spdlog::info("job={} worker={} lease={} event=late-result dropped", lj->second,
                         req.worker_id(), lid);
            out->set_merged(false);
            out->set_note("lease expired or revoked: result dropped");
            return Status::OK;
        }
        jobId = it->second.jobId;
        unit = it->second.unit;
        if (const Job* j = findJob(jobId)) {
            // Filters reach at most 16 pixels (their radius limit) beyond the tile.
            constexpr int kMaxBorder = 16;
            expected = j->tiles[unit % uint32_t(j->tiles.size())];
            allowed = expected.expanded(kMaxBorder)
                          .intersect(Rect{0, 0, j->rec.spec.width(), j->rec.spec.height()});
        }
        if (req.result_case() != v1::CompleteWorkRequest::kTileExr) {
            Job& j = *findJob(jobId);
            leases_.erase(it);
            completedLeases_.insert(lid);
            --j.leased;
            std::string msg = req.has_error() ? req.error() : "the worker sent no result";
            failUnit(j, unit, req.worker_id(), msg);
            out->set_merged(false);
            out->set_note("failure recorded");
            return Status::OK;
        }
    }

    // Decoding is the expensive part: do it without holding the lock.
    const auto mergeStart = Clock::now();
    WeightedTile tile;
    std::string bad;
    try {
        // The header first: a window the unit cannot have is refused before OpenEXR
        // allocates for it.
        Rect win = peekTileExrDataWindow(req.tile_exr());
        if (!allowed.contains(win) || !win.contains(expected))
            bad = fmt::format("the tile's data window ({}, {})–({}, {}) does not fit the unit",
                              win.x0, win.y0, win.x1, win.y1);
        else
            tile = decodeTileExr(req.tile_exr());
    } catch (const Error& e) {
        bad = e.what();
    }
    const uint32_t crc = bad.empty() ? Journal::checksum(req.tile_exr()) : 0;

    std::unique_lock<std::mutex> lk(mu_);
    tileBytes_ += req.tile_exr().size();
    auto it = leases_.find(lid);
    Job* jp = findJob(jobId);
    if (it == leases_.end() || !jp) {
        if (jp) ++jp->rec.duplicates;
        completedLeases_.insert(lid);
        out->set_merged(false);
        out->set_note("lease expired or revoked while decoding: result dropped");
        return Status::OK;
    }
    Job& j = *jp;
    leases_.erase(it);
    completedLeases_.insert(lid);
    --j.leased;
    if (bad.empty()) bad = checkTile(j, unit, tile);
    if (!bad.empty()) {
        failUnit(j, unit, req.worker_id(), "bad tile result: " + bad);
        out->set_merged(false);
        out->set_note(bad);
        return Status::OK;
    }
    if (j.units[unit].state == UnitState::Done || j.units[unit].state == UnitState::Merging ||
        farm::isTerminal(j.rec.state)) {
        ++j.rec.duplicates;
        out->set_merged(false);
        out->set_note("unit already merged: dropped");
        return Status::OK;
    }

    // Durable before acknowledged: the journal record is synced (outside the lock, so that
    // one fsync covers the records of every merge that arrives meanwhile: group commit)
    // before the tile is merged and the worker told.
    j.units[unit].state = UnitState::Merging;
    j.inflight[unit] = &req.tile_exr();
    std::shared_ptr<Journal> journal = j.journal;
    std::string ioError;
    try {
        const uint64_t ticket = journal->append(unit, req.tile_exr(), crc);
        lk.unlock();
        journal->sync(ticket);
        lk.lock();
    } catch (const Error& e) {
        if (!lk.owns_lock()) lk.lock();
        ioError = e.what();
    }
    j.inflight.erase(unit);
    if (!ioError.empty()) {
        spdlog::error("job={} unit={} event=journal-failed error=\"{}\"", j.rec.id, unit, ioError);
        if (!farm::isTerminal(j.rec.state)) queueUnit(j, unit, j.units[unit].key);
        workCv_.notify_all();
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot record the result: {}", ioError));
    }
    if (farm::isTerminal(j.rec.state)) {
        ++j.rec.duplicates;
        out->set_merged(false);
        out->set_note("the job ended while the result was being recorded: dropped");
        return Status::OK;
    }
    mergeTile(j, unit, tile, req.worker_id());
    noteUnitTime(j, unit, req.render_seconds());
    ++merges_;
    mergeSeconds_ += std::chrono::duration<double>(Clock::now() - mergeStart).count();
    spdlog::debug("job={} unit={} worker={} lease={} event=merged done={}/{}", j.rec.id, unit,
                  req.worker_id(), lid, j.done, j.units.size());
    pushEvent(j, v1::EVENT_KIND_UNIT_DONE, "", req.worker_id(), int(unit));
    out->set_merged(true);
    if (j.pending.empty() && j.leased == 0 && j.inflight.empty()) finish(j);
    return Status::OK;
}

uint64_t passSppForUnitTime(uint64_t spp, uint64_t tilePixels, uint64_t tiles,
                            double samplesPerSecond, double unitSeconds, uint32_t workersOnline) {
    const uint64_t finest = std::max<uint64_t>(1, (spp + 7) / 8);  // makePasses' default
    if (!(samplesPerSecond > 0) || !(unitSeconds > 0) || tilePixels == 0 || tiles == 0)
        return finest;
    const uint64_t minPasses =
        std::max<uint64_t>(4, (2 * uint64_t(workersOnline) + tiles - 1) / tiles);
    const uint64_t coarsest = std::max<uint64_t>(finest, spp / minPasses);
    const double want = unitSeconds * samplesPerSecond / double(tilePixels);
    if (!(want < double(coarsest))) return coarsest;
    return std::clamp<uint64_t>(uint64_t(std::llround(want)), finest, coarsest);
}

std::string Coordinator::rateKey(const v1::JobSpec& s) {
    return s.manifest().scene().digest().sha256() + "/" + s.integrator();
}

void Coordinator::noteUnitTime(const Job& j, uint32_t unit, double seconds) {
    if (!(seconds > 0) || !std::isfinite(seconds)) return;
    const Rect& r = j.tiles[unit % uint32_t(j.tiles.size())];
    const double samples =
        double(r.area()) * double(j.passes[unit / uint32_t(j.tiles.size())].count());
    // Decay: the latest ~20 units count, so a worker's first unit (which also loaded the
    // scene) and a changed farm fade out.
    constexpr double kKeep = 0.95;
    if (unitRates_.size() > 10000) unitRates_.clear();  // scenes come and go; relearnt
    for (const std::string& key : {rateKey(j.rec.spec), std::string()}) {
        UnitRate& u = unitRates_[key];
        u.samples = u.samples * kKeep + samples;
        u.seconds = u.seconds * kKeep + seconds;
    }
}

std::string Coordinator::checkTile(const Job& j, uint32_t unit, const WeightedTile& tile) const {
    if (unit >= j.units.size()) return fmt::format("unit {} is not part of the job", unit);
    const uint32_t tileIdx = unit % uint32_t(j.tiles.size()), pass = unit / uint32_t(j.tiles.size());
    const Rect& want = j.tiles[tileIdx];
    if (tile.imageWidth != j.rec.spec.width() || tile.imageHeight != j.rec.spec.height())
        return fmt::format("tile is of a {}x{} image, the job's is {}x{}", tile.imageWidth,
                           tile.imageHeight, j.rec.spec.width(), j.rec.spec.height());
    if (!(tile.tile == want)) return "tile rectangle does not match the unit";
    if (tile.sampleBegin != j.passes[pass].begin || tile.sampleEnd != j.passes[pass].end)
        return "tile sample range does not match the unit";
    return {};
}

void Coordinator::mergeTile(Job& j, uint32_t unit, const WeightedTile& tile,
                            const std::string& workerId) {
    const uint32_t tileIdx = unit % uint32_t(j.tiles.size()), pass = unit / uint32_t(j.tiles.size());
    j.units[unit].state = UnitState::Done;
    ++j.done;
    ++j.passDone[pass];
    ++j.mergedSinceCheckpoint;
    if (auto w = workers_.find(workerId); w != workers_.end()) ++w->second.done;
    bool passAdvanced = false;
    while (j.passesDone < j.passes.size() && j.passDone[j.passesDone] == j.tiles.size()) {
        ++j.passesDone;
        passAdvanced = true;
    }
    j.estimator.add(tile);
    if (j.adaptive) {
        refine(j, tileIdx);
    } else if (passAdvanced) {
        double e = j.estimator.estimatedRelMSE();
        j.errorEstimate = std::isnan(e) ? -1.0 : e;
    }
}

void Coordinator::finish(Job& j) {
    j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    Image img = image(j);
    fs::path exr = resultsDir_ / (j.rec.id + ".exr"), png = resultsDir_ / (j.rec.id + ".png");
    try {
        writeExr(exr.string(), img, metadata(j));
        writePng(png.string(), img);
        j.rec.resultExr = exr.string();
        j.rec.resultPng = png.string();
        setState(j, v1::JOB_STATE_DONE,
                 fmt::format("{} units merged, {} duplicates dropped", j.done, j.rec.duplicates));
    } catch (const std::exception& e) {
        j.rec.error = fmt::format("cannot write the result: {}", e.what());
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
    }
}

void Coordinator::queueUnit(Job& j, uint32_t u, double key) {
    j.units[u].key = key;
    j.units[u].state = UnitState::Pending;
    j.pending.insert({key, u});
}

void Coordinator::refine(Job& j, uint32_t tile) {
    ++j.tileMerged[tile];
    // Only this tile's own pixels changed much; its neighbours' estimates move a little with
    // its border splats and are refreshed at their own next merge.
    double e = j.estimator.tileRelMSE(j.tiles[tile]);
    j.tileError[tile] = std::isnan(e) ? INFINITY : e;
    scheduleRefinement(j);
}

void Coordinator::scheduleRefinement(Job& j) {
    const uint32_t nTiles = uint32_t(j.tiles.size()), nPasses = uint32_t(j.passes.size());
    for (uint32_t m : j.tileMerged)
        if (m < j.minPasses) return;  // targets need every tile's error

    // As in the local target-error render (worker/src/render/adaptive.cpp): tile t's error
    // falls as c_t / n_t, and the image error (area-weighted mean of tile errors) is cheapest
    // for a given number of samples when tile errors are ∝ √c_t. So t's target is
    // E·√c_t / mean(√c) and the job ends when every tile is below its target or at the cap.
    const double E = j.rec.spec.target_error();
    double sumA = 0, sumARoot = 0, sumAErr = 0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        double a = double(j.tiles[t].area());
        double n = double(j.passes[j.tileMerged[t] - 1].end);
        sumA += a;
        sumAErr += a * j.tileError[t];
        sumARoot += a * std::sqrt(std::max(j.tileError[t], 0.0) * n);
    }
    j.errorEstimate = std::isfinite(sumAErr) ? sumAErr / sumA : -1.0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        if (j.tileScheduled[t] != j.tileMerged[t] || j.tileScheduled[t] >= nPasses) continue;
        double n = double(j.passes[j.tileMerged[t] - 1].end);
        double target = sumARoot > 0 ? E * std::sqrt(j.tileError[t] * n) * sumA / sumARoot : E;
        if (!(j.tileError[t] > target)) continue;
        // Passes the tile still needs if its error keeps falling as 1/n, at most as many as
        // it has (the estimate is noisy) and at least one.
        double more = std::ceil(double(j.tileMerged[t]) * (j.tileError[t] / target - 1.0));
        uint32_t k = uint32_t(std::clamp(more, 1.0, double(j.tileMerged[t])));
        k = std::min(k, nPasses - j.tileScheduled[t]);
        for (uint32_t q = 0; q < k; ++q)
            queueUnit(j, (j.tileScheduled[t] + q) * nTiles + t, -j.tileError[t] / target);
        j.tileScheduled[t] += k;
    }
    workCv_.notify_all();
}

Image Coordinator::image(const Job& j) const {
    // With tiles at different sample counts only the estimator's per-tile normalisation
    // keeps tile edges unbiased; a uniform job keeps the plain merge, bit-identical to a
    // local render.
    return j.adaptive ? j.estimator.resolve() : acc(j).resolve();
}

// ---- durability ------------------------------------------------------------------------

namespace {

constexpr uint32_t kCheckpointMagic = 0x4b435354;  // "TSCK"
constexpr uint32_t kCheckpointVersion = 1;

}  // namespace

void Coordinator::blobStored(const Digest& d) {
    try {
        store_->saveBlob(d, farm::nowUnix());
    } catch (const Error& e) {
        spdlog::error("event=store-failed blob={} error=\"{}\"", d.str(), e.what());
    }
}

Coordinator::Snapshot Coordinator::snapshot(Job& j) {
    Snapshot s;
    s.job = &j;
    const uint32_t n = uint32_t(j.units.size());
    s.bytes.resize(12 + (n + 7) / 8);
    auto put32 = [&](size_t off, uint32_t v) { std::memcpy(&s.bytes[off], &v, 4); };
    put32(0, kCheckpointMagic);
    put32(4, kCheckpointVersion);
    put32(8, n);
    for (uint32_t u = 0; u < n; ++u)
        if (j.units[u].state == UnitState::Done) s.bytes[12 + u / 8] |= char(1 << (u % 8));
    s.bytes += j.estimator.save();
    // Results synced to the old journal but not merged yet are not in this snapshot: the new
    // journal carries them, so the old files can go once the checkpoint is in place.
    std::vector<std::pair<uint32_t, const std::string*>> carry(j.inflight.begin(),
                                                               j.inflight.end());
    s.obsolete = j.journal->rotate(carry);
    j.lastCheckpoint = Clock::now();
    j.mergedSinceCheckpoint = 0;
    j.checkpointing = true;
    persist(j);
    return s;
}

void Coordinator::writeCheckpoint(Snapshot& s) {
    Job& j = *s.job;
    std::string error;
    try {
        Journal::writeCheckpoint(jobDir(j.rec.id), s.bytes, opts_.fsync);
    } catch (const std::exception& e) {
        error = e.what();
    }
    std::lock_guard<std::mutex> g(mu_);
    j.checkpointing = false;
    if (!error.empty()) {
        // The old journals stay, so nothing is lost; the next checkpoint tries again.
        spdlog::error("job={} event=checkpoint-failed error=\"{}\"", j.rec.id, error);
        return;
    }
    if (j.journal) {
        j.journal->retire(s.obsolete);
    } else if (farm::isTerminal(j.rec.state)) {
        std::error_code ec;
        fs::remove_all(jobDir(j.rec.id), ec);
    }
    spdlog::debug("job={} event=checkpoint bytes={}", j.rec.id, s.bytes.size());
}

void Coordinator::checkpointDue(bool all) {
    std::vector<Snapshot> todo;
    {
        std::lock_guard<std::mutex> g(mu_);
        auto now = Clock::now();
        for (auto& [id, jp] : jobs_) {
            Job& j = *jp;
            if (farm::isTerminal(j.rec.state) || !j.journal || j.checkpointing ||
                j.mergedSinceCheckpoint == 0)
                continue;
            if (all || now - j.lastCheckpoint >= opts_.checkpointEvery ||
                j.journal->bytesSinceRotate() >= opts_.checkpointJournalBytes)
                todo.push_back(snapshot(j));
        }
    }
    for (Snapshot& s : todo) writeCheckpoint(s);
}

void Coordinator::flush() { checkpointDue(true); }

void Coordinator::recover() {
    std::vector<JobRecord> recs = store_->loadJobs();
    for (JobRecord& r : recs) {
        auto job = std::make_unique<Job>();
        Job& j = *job;
        j.rec = std::move(r);
        j.order = j.rec.seq;
        nextJob_ = std::max(nextJob_, j.order + 1);
        try {
            setupUnits(j, std::numeric_limits<uint64_t>::max());
        } catch (const Error& e) {
            spdlog::error("job={} event=unrecoverable error=\"{}\"", j.rec.id, e.what());
            continue;
        }
        j.renderSeconds = j.rec.renderSeconds;
        j.errorEstimate = j.rec.errorEstimate;
        if (farm::isTerminal(j.rec.state)) {
            // Listed with its record; its units count as they ended.
            j.estimator = ErrorEstimator();
            if (j.rec.state == v1::JOB_STATE_DONE) j.done = uint32_t(j.units.size());
            jobs_[j.rec.id] = std::move(job);
            continue;
        }
        try {
            resume(j);
        } catch (const std::exception& e) {
            j.rec.error = fmt::format("cannot resume after a restart: {}", e.what());
            spdlog::error("job={} event=resume-failed error=\"{}\"", j.rec.id, e.what());
            jobs_[j.rec.id] = std::move(job);
            setState(*jobs_[j.rec.id], v1::JOB_STATE_FAILED, jobs_[j.rec.id]->rec.error);
            continue;
        }
        Job* jp = job.get();
        jobs_[j.rec.id] = std::move(job);
        if (jp->pending.empty() && jp->leased == 0) finish(*jp);
    }
}

void Coordinator::resume(Job& j) {
    const fs::path dir = jobDir(j.rec.id);
    const uint32_t n = uint32_t(j.units.size()), nTiles = uint32_t(j.tiles.size());
    uint32_t fromCheckpoint = 0;
    std::string cp = Journal::readCheckpoint(dir);
    if (!cp.empty()) {
        uint32_t magic = 0, version = 0, units = 0;
        if (cp.size() >= 12) {
            std::memcpy(&magic, &cp[0], 4);
            std::memcpy(&version, &cp[4], 4);
            std::memcpy(&units, &cp[8], 4);
        }
        if (magic != kCheckpointMagic || version != kCheckpointVersion || units != n ||
            cp.size() < 12 + (n + 7) / 8)
            throwError("{} is not a checkpoint of this job", (dir / "checkpoint.bin").string());
        j.estimator.load(cp.substr(12 + (n + 7) / 8));
        if (j.estimator.width() != j.rec.spec.width() || j.estimator.height() != j.rec.spec.height())
            throwError("the checkpoint is of another image size");
        for (uint32_t u = 0; u < n; ++u)
            if (cp[12 + u / 8] & char(1 << (u % 8))) {
                j.units[u].state = UnitState::Done;
                ++fromCheckpoint;
            }
    }
    uint32_t replayed = 0, skipped = 0;
    size_t torn = Journal::replay(dir, [&](uint32_t u, std::string bytes) {
        if (u >= n || j.units[u].state == UnitState::Done) {
            ++skipped;  // also the carried copies of records the checkpoint already holds
            return;
        }
        WeightedTile t;
        try {
            t = decodeTileExr(bytes);
        } catch (const Error& e) {
            spdlog::warn("job={} unit={} event=journal-record-dropped error=\"{}\"", j.rec.id, u,
                         e.what());
            return;
        }
        if (std::string bad = checkTile(j, u, t); !bad.empty()) {
            spdlog::warn("job={} unit={} event=journal-record-dropped error=\"{}\"", j.rec.id, u, bad);
            return;
        }
        j.estimator.add(t);
        j.units[u].state = UnitState::Done;
        ++replayed;
        spdlog::debug("job={} unit={} event=replayed", j.rec.id, u);
    });
    // Counters, passes and (target-error jobs) per-tile progress from the merged set.
    for (uint32_t u = 0; u < n; ++u) {
        if (j.units[u].state != UnitState::Done) continue;
        ++j.done;
        ++j.passDone[u / nTiles];
        if (j.adaptive) ++j.tileMerged[u % nTiles];
    }
    while (j.passesDone < j.passes.size() && j.passDone[j.passesDone] == nTiles) ++j.passesDone;
    for (auto& [u, a] : store_->loadUnitAttempts(j.rec.id))
        if (u < n) j.units[u].attempts = a;
    if (!j.adaptive) {
        for (uint32_t u = 0; u < n; ++u)
            if (j.units[u].state != UnitState::Done) j.pending.insert({0.0, u});
        if (j.passesDone >= 2) {
            double e = j.estimator.estimatedRelMSE();
            j.errorEstimate = std::isnan(e) ? -1.0 : e;
        }
    } else {
        // Every tile gets back the passes it was given below its highest merged one (units in
        // flight at the crash), and at least the minimum; the targets then decide the rest.
        for (uint32_t t = 0; t < nTiles; ++t) {
            uint32_t upTo = j.minPasses;
            for (uint32_t p = 0; p < j.passes.size(); ++p)
                if (j.units[p * nTiles + t].state == UnitState::Done) upTo = std::max(upTo, p + 1);
            for (uint32_t p = 0; p < upTo; ++p)
                if (j.units[p * nTiles + t].state != UnitState::Done)
                    queueUnit(j, p * nTiles + t, 0.0);
            j.tileScheduled[t] = upTo;
            double e = j.estimator.tileRelMSE(j.tiles[t]);
            j.tileError[t] = std::isnan(e) ? INFINITY : e;
        }
        scheduleRefinement(j);
    }
    j.journal = std::make_shared<Journal>(dir, opts_.fsync);
    j.mergedSinceCheckpoint = replayed;  // folds the replayed journals at the next checkpoint
    j.lastCheckpoint = Clock::now() - opts_.checkpointEvery;
    j.startedSteady = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(j.rec.renderSeconds));
    spdlog::info("job={} event=resumed state={} merged={} from_checkpoint={} replayed={} "
                 "skipped={} torn={} pending={}",
                 j.rec.id, farm::stateName(j.rec.state), j.done, fromCheckpoint, replayed, skipped,
                 torn, j.pending.size());
    pushEvent(j, v1::EVENT_KIND_STATE, "resumed after a coordinator restart");
}

// ---- Dashboard and metrics (issue 10) ----

bool Coordinator::isOnline(const Worker& w) const {
    // The same rule as listWorkers.
    auto offline = std::max(opts_.leaseTtl * 3, std::chrono::milliseconds(10000));
    return Clock::now() - w.lastSeen < offline;
}

Status Coordinator::setPriority(const std::string& id, int priority, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    if (farm::isTerminal(j->rec.state))
        return Status(StatusCode::FAILED_PRECONDITION,
                      fmt::format("job {} is {}: its priority no longer matters", id,
                                  farm::stateName(j->rec.state)));
    if (j->rec.spec.priority() != priority) {
        spdlog::info("job={} event=priority from={} to={}", id, j->rec.spec.priority(), priority);
        j->rec.spec.set_priority(priority);
        persist(*j);
        // Idle long polls re-run assign with the new order.
        workCv_.notify_all();
    }
    fillInfo(*j, out);
    return Status::OK;
}

Status Coordinator::preview(const std::string& id, float exposure, std::string* png,
                            uint64_t* sppReached) {
    Image img;
    std::string finalExr;
    {
        std::lock_guard<std::mutex> g(mu_);
        Job* j = findJob(id);
        if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
        *sppReached = j->passesDone ? j->passes[j->passesDone - 1].end : 0;
        if (j->rec.state == v1::JOB_STATE_DONE && !j->rec.resultExr.empty())
            finalExr = j->rec.resultExr;
        else
            img = image(*j);
    }
    try {
        if (!finalExr.empty()) img = readExr(finalExr);
        *png = encodePng(img, exposure);
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

Status Coordinator::tileStats(const std::string& id, std::vector<TileStat>* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    out->clear();
    out->reserve(j->tiles.size());
    const size_t nTiles = j->tiles.size();
    for (size_t ti = 0; ti < nTiles; ++ti) {
        const Rect& r = j->tiles[ti];
        TileStat t;
        t.rect = r;
        for (size_t p = 0; p < j->passes.size(); ++p) {
            if (j->units[p * nTiles + ti].state != UnitState::Done) continue;
            t.spp += j->passes[p].end - j->passes[p].begin;
            ++t.passes;
        }
        if (t.passes >= 2) {
            // A done job's estimator is freed: target-error jobs still have each tile's last
            // estimate, uniform ones only the image's.
            double e = j->estimator.width() > 0 ? j->estimator.tileRelMSE(r)
                       : ti < j->tileError.size() ? j->tileError[ti]
                                                   : NAN;
            t.relMse = std::isfinite(e) ? e : -1.0;
        }
        out->push_back(t);
    }
    return Status::OK;
}

Status Coordinator::convergence(const std::string& id, std::vector<ConvergencePoint>* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = findJob(id);
    if (!j) return Status(StatusCode::NOT_FOUND, fmt::format("no job '{}'", id));
    out->clear();
    double last = -1;
    for (const auto& e : j->events) {
        if (e.error_estimate() < 0 || e.error_estimate() == last) continue;
        last = e.error_estimate();
        ConvergencePoint p;
        p.seconds = std::max(0.0, e.time_unix() - j->rec.startedUnix);
        p.spp = e.spp_reached();
        p.errorEstimate = e.error_estimate();
        out->push_back(p);
    }
    return Status::OK;
}

std::map<std::string, std::vector<std::string>> Coordinator::blocklists() {
    std::lock_guard<std::mutex> g(mu_);
    std::map<std::string, std::vector<std::string>> out;
    for (auto& [id, j] : jobs_)
        for (auto& [worker, failures] : j->rec.workerFailures)
            if (failures >= opts_.blocklistAfter) out[worker].push_back(id);
    return out;
}

Coordinator::Metrics Coordinator::metrics() {
    std::lock_guard<std::mutex> g(mu_);
    Metrics m;
    for (auto& [id, jp] : jobs_) {
        const Job& j = *jp;
        ++m.jobsByState[j.rec.state];
        m.unitsDone += j.done;
        m.unitsLeased += j.leased;
        m.unitsPending += j.pending.size();
        m.duplicatesDropped += j.rec.duplicates;
        m.failedAttempts += j.rec.failedAttempts;
        // A done job's buffer is freed; its record keeps the count.
        m.invalidSamples += acc(j).width() > 0 ? acc(j).invalidSamples() : j.rec.invalidSamples;
    }
    m.leasesActive = leases_.size();
    m.leaseExpiries = leaseExpiries_;
    m.workersRegistered = workers_.size();
    for (auto& [id, w] : workers_) m.workersOnline += isOnline(w) ? 1 : 0;
    m.merges = merges_;
    m.mergeSeconds = mergeSeconds_;
    m.tileBytesReceived = tileBytes_;
    return m;
}

}  // namespace tessera::coord
