// The merger: a returned tile is checked against its unit's contract, decoded outside the
// lock, made durable in the job's journal (group commit) and merged exactly once; a job
// whose units are all in writes its result.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "coordinator.h"
#include "tessera/error.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

TileContract Coordinator::contract(const Job& j, uint32_t unit) const {
    const auto& spec = j.rec.spec;
    const UnitId id = unitId(j, unit);
    TileContract c;
    c.tile = j.tiles[id.tile];
    c.imageWidth = spec.width();
    c.imageHeight = spec.height();
    c.sampleBegin = j.passes[id.pass].begin;
    c.sampleEnd = j.passes[id.pass].end;
    if (spec.has_filter()) {
        c.region = regionOf(c.tile, spec.filter().border(), c.imageWidth, c.imageHeight);
        c.weightsKnown = true;
        c.weightMin = spec.filter().weight_min();
        c.weightMax = spec.filter().weight_max();
    } else if (hasBuffer(j)) {
        // Without the filter's facts, a tile's results must at least agree with each other.
        c.region = j.estimator.regionOf(c.tile);
    }
    return c;
}

Status Coordinator::complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    if (req.release_lease_ids_size() > int(kMaxLeasesPerWorker))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a result gives back at most {} leases, not {}",
                                  kMaxLeasesPerWorker, req.release_lease_ids_size()));
    Status s = completeResult(req, out);
    if (!s.ok() || (req.want_units() == 0 && req.release_lease_ids().empty())) return s;
    // After the result is recorded, so that the next units are chosen knowing it (a failure
    // counts against the worker before it gets more of the job).
    std::lock_guard<std::mutex> g(mu_);
    release(req.worker_id(), req.release_lease_ids());
    if (req.want_units() > 0 && workers_.count(req.worker_id()) && !storage_.failing() &&
        !stopping_)
        grant(req.worker_id(), req.want_units(), out->mutable_next());
    return s;
}

Status Coordinator::completeResult(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    const std::string& lid = req.lease_id();
    std::string jobId;
    uint32_t unit = 0;
    TileContract want;
    bool needBuffer = false;
    {
        std::lock_guard<std::mutex> g(mu_);
        if (auto w = workers_.find(req.worker_id()); w != workers_.end()) {
            w->second.lastSeen = Clock::now();
            w->second.lastSeenUnix = farm::nowUnix();
        }
        const Lease* active = leases_.find(lid);
        const LeaseTable::Ended* ended = active ? nullptr : leases_.ended(lid);
        if (!active && !ended)
            return Status(StatusCode::NOT_FOUND,
                          fmt::format("unknown lease '{}'", lid.substr(0, 64)));
        // Only the worker the lease was handed to may complete or fail it: anything else would
        // let one worker void another's work.
        if ((active ? active->workerId : ended->workerId) != req.worker_id())
            return Status(StatusCode::PERMISSION_DENIED,
                          fmt::format("lease {} was not handed to worker '{}'", lid,
                                      req.worker_id().substr(0, 64)));
        if (ended && ended->completed) {
            out->set_merged(false);
            out->set_note("lease already completed");
            return Status::OK;
        }
        if (ended) {
            Job* j = findJob(ended->jobId);
            if (j && req.has_tile_exr()) ++j->rec.duplicates;
            spdlog::info("job={} worker={} lease={} event=late-result dropped", ended->jobId,
                         req.worker_id(), lid);
            leases_.markCompleted(lid);
            out->set_merged(false);
            out->set_note("lease expired or revoked: result dropped");
            return Status::OK;
        }
        jobId = active->jobId;
        unit = active->unit;
        Job& j = *findJob(jobId);
        if (req.result_case() != v1::CompleteWorkRequest::kTileExr) {
            leases_.end(lid, /*completed=*/true);
            --j.leased;
            std::string msg = req.has_error() ? req.error() : "the worker sent no result";
            if (msg.size() > kMaxMessageTextBytes) msg = msg.substr(0, kMaxMessageTextBytes) + "…";
            failUnit(j, unit, req.worker_id(), msg);
            out->set_merged(false);
            out->set_note("failure recorded");
            return Status::OK;
        }
        // Nothing can be made durable now: the lease stays, the worker retries later.
        if (storage_.failing())
            return Status(
                StatusCode::UNAVAILABLE,
                fmt::format("the coordinator cannot record results now: {}", storage_.message()));
        want = contract(j, unit);
        // One call allocates; the results that arrive meanwhile wait for its buffer instead of
        // each allocating one (a fleet's first wave would otherwise hold one per worker).
        needBuffer = !hasBuffer(j) && !j.allocatingBuffer;
        if (needBuffer) j.allocatingBuffer = true;
    }

    // Decoding and checking every value is the expensive part: without the lock.
    const auto mergeStart = Clock::now();
    WeightedTile tile;
    std::string bad;
    try {
        // The header first: a window the unit cannot have is refused before OpenEXR
        // allocates for it.
        bad = checkDataWindow(want, peekTileExrDataWindow(req.tile_exr()));
        if (bad.empty()) {
            tile = decodeTileExr(req.tile_exr());
            bad = checkTileResult(want, tile);
        }
    } catch (const std::exception& e) {
        bad = e.what();
    }
    const uint32_t crc = bad.empty() ? Journal::checksum(req.tile_exr()) : 0;
    // A job's first merge allocates its buffers (136 bytes a pixel: seconds for a large
    // image), here rather than under the lock that every call needs.
    ErrorEstimator fresh;
    if (bad.empty() && needBuffer) fresh.reset(want.imageWidth, want.imageHeight);

    std::unique_lock<std::mutex> lk(mu_);
    if (needBuffer) {
        if (Job* jp = findJob(jobId)) {
            if (!hasBuffer(*jp) && fresh.width() > 0 && !farm::isTerminal(jp->rec.state))
                jp->estimator = std::move(fresh);
            jp->allocatingBuffer = false;
        }
        bufferCv_.notify_all();
    } else {
        bufferCv_.wait(lk, [&] {
            Job* jp = findJob(jobId);
            return !jp || !jp->allocatingBuffer || stopping_;
        });
    }
    tileBytes_ += req.tile_exr().size();
    const bool stillActive = leases_.find(lid) != nullptr;
    Job* jp = findJob(jobId);
    if (!stillActive || !jp) {
        if (jp) ++jp->rec.duplicates;
        leases_.end(lid, /*completed=*/true);
        leases_.markCompleted(lid);
        out->set_merged(false);
        out->set_note("lease expired or revoked while decoding: result dropped");
        return Status::OK;
    }
    Job& j = *jp;
    if (!hasBuffer(j) && fresh.width() > 0 && !farm::isTerminal(j.rec.state))
        j.estimator = std::move(fresh);
    // The region of a job without filter facts may have been fixed by a result merged
    // meanwhile.
    if (bad.empty() && !want.region) {
        if (auto r = hasBuffer(j) ? j.estimator.regionOf(want.tile) : std::nullopt;
            r && !(*r == tile.region))
            bad = checkDataWindow(contract(j, unit), tile.region);
    }
    if (!bad.empty()) {
        leases_.end(lid, /*completed=*/true);
        --j.leased;
        failUnit(j, unit, req.worker_id(), "bad tile result: " + bad);
        out->set_merged(false);
        out->set_note(bad);
        return Status::OK;
    }
    if (storage_.failing())
        return Status(
            StatusCode::UNAVAILABLE,
            fmt::format("the coordinator cannot record results now: {}", storage_.message()));
    leases_.end(lid, /*completed=*/true);
    --j.leased;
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
    } catch (const std::exception& e) {
        if (!lk.owns_lock()) lk.lock();
        ioError = e.what();
    }
    j.inflight.erase(unit);
    if (!ioError.empty()) {
        storage_.failed("recording a result of " + j.rec.id, ioError);
        if (!farm::isTerminal(j.rec.state)) queueUnit(j, unit, j.units[unit].key);
        workCv_.notify_all();
        return Status(StatusCode::UNAVAILABLE,
                      fmt::format("the coordinator cannot record the result: {}", ioError));
    }
    storage_.succeeded();
    if (farm::isTerminal(j.rec.state)) {
        ++j.rec.duplicates;
        out->set_merged(false);
        out->set_note("the job ended while the result was being recorded: dropped");
        return Status::OK;
    }
    bool passCompleted = false;
    try {
        passCompleted = mergeTile(j, unit, tile, req.worker_id());
    } catch (const std::exception& e) {
        // The checks above make this unreachable; should it happen, the job ends with the
        // reason instead of waiting forever for a unit that can never be merged.
        j.rec.error = fmt::format("unit {} could not be merged: {}", unit, e.what());
        spdlog::error("job={} unit={} event=merge-failed error=\"{}\"", j.rec.id, unit, e.what());
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
        out->set_merged(false);
        out->set_note(j.rec.error);
        return Status::OK;
    }
    noteUnitTime(j, unit, req.render_seconds());
    noteMerged(j, unit, req.worker_id(), req.render_seconds());
    // What the unit cost the worker: its CPU seconds, else its wall time on every thread.
    double cpu = req.cpu_seconds();
    if (!(cpu > 0 && std::isfinite(cpu))) {
        auto w = workers_.find(req.worker_id());
        const double r =
            std::isfinite(req.render_seconds()) ? std::max(0.0, req.render_seconds()) : 0;
        cpu = r * double(w != workers_.end() ? std::max(1, w->second.rec.threads) : 1);
    }
    j.cpuSeconds += std::min(cpu, 1e7);
    const bool last = j.pending.empty() && j.leased == 0 && j.inflight.empty();
    if (j.log.due(j.done, passCompleted, last)) logRow(j);
    ++merges_;
    mergeSeconds_ += std::chrono::duration<double>(Clock::now() - mergeStart).count();
    spdlog::debug("job={} unit={} worker={} lease={} event=merged done={}/{}", j.rec.id, unit,
                  req.worker_id(), lid, j.done, j.units.size());
    pushEvent(j, v1::EVENT_KIND_UNIT_DONE, "", req.worker_id(), int(unit));
    out->set_merged(true);
    if (j.pending.empty() && j.leased == 0 && j.inflight.empty()) finish(j);
    return Status::OK;
}

bool Coordinator::mergeTile(Job& j, uint32_t unit, const WeightedTile& tile,
                            const std::string& workerId) {
    const auto [tileIdx, pass] = unitId(j, unit);
    // First, as the only step that can throw: a refused tile changes nothing.
    buffer(j).add(tile);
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
    if (j.adaptive) {
        refine(j, tileIdx);
    } else if (passAdvanced) {
        double e = j.estimator.estimatedRelMSE();
        j.errorEstimate = std::isnan(e) ? -1.0 : e;
    }
    return passAdvanced;
}

void Coordinator::finish(Job& j) {
    j.renderSeconds = std::chrono::duration<double>(Clock::now() - j.startedSteady).count();
    Image img = image(j);
    fs::path exr = resultsDir_ / (j.rec.id + ".exr"), png = resultsDir_ / (j.rec.id + ".png");
    try {
        writeExr(exr.string(), img, metadata(j, /*partial=*/false));
        writePng(png.string(), img);
        j.rec.resultExr = exr.string();
        j.rec.resultPng = png.string();
        setState(j, v1::JOB_STATE_DONE,
                 fmt::format("{} units merged, {} duplicates dropped", j.done, j.rec.duplicates));
        j.finishPending = false;
    } catch (const std::exception& e) {
        // Every unit is merged and journaled: the job waits (running) until the result can
        // be written, instead of failing for a disk that comes back.
        storage_.failed("writing the result of " + j.rec.id, e.what());
        j.finishPending = true;
    }
}

void Coordinator::retryPendingFinishes() {
    std::lock_guard<std::mutex> g(mu_);
    for (auto& [id, j] : jobs_)
        if (j->finishPending && !farm::isTerminal(j->rec.state)) finish(*j);
}

Image Coordinator::image(const Job& j) const {
    // With tiles at different sample counts only the estimator's per-tile normalisation
    // keeps tile edges unbiased; a uniform job keeps the plain merge, bit-identical to a
    // local render.
    return j.adaptive ? j.estimator.resolve() : acc(j).resolve();
}

}  // namespace tessera::coord
