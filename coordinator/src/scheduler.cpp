// The scheduler: how a job is cut into units, which job and unit a worker gets next, unit
// sizing from measured render times, failed attempts and blocklists, and the extra passes
// of target-error jobs. The decisions that need no coordinator state are free functions
// (scheduler.h), tested on their own.
#include "scheduler.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "coordinator.h"
#include "random_id.h"
#include "tessera/error.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

bool ranksBefore(const JobRank& a, const JobRank& b) {
    if (a.priority != b.priority) return a.priority > b.priority;
    if (a.served != b.served) return a.served < b.served;
    return a.order < b.order;
}

Refinement planRefinement(const TileProgress& p) {
    Refinement r;
    const uint32_t nTiles = uint32_t(p.tiles.size()), nPasses = uint32_t(p.passes.size());
    for (uint32_t m : p.merged)
        if (m < p.minPasses || m == 0) return r;  // targets need every tile's error
    r.ready = true;
    // As in the local target-error render (worker/src/render/adaptive.cpp).
    const double E = p.target;
    double sumA = 0, sumARoot = 0, sumAErr = 0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        double a = double(p.tiles[t].area());
        double n = double(p.passes[p.merged[t] - 1].end);
        sumA += a;
        sumAErr += a * p.error[t];
        sumARoot += a * std::sqrt(std::max(p.error[t], 0.0) * n);
    }
    r.imageError = std::isfinite(sumAErr) ? sumAErr / sumA : -1.0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        if (p.scheduled[t] != p.merged[t] || p.scheduled[t] >= nPasses) continue;
        double n = double(p.passes[p.merged[t] - 1].end);
        double target = sumARoot > 0 ? E * std::sqrt(p.error[t] * n) * sumA / sumARoot : E;
        // Below its target on an estimate that cannot be trusted yet (heavy tails, too few
        // independent groups): one more pass, as the local render does.
        if (!(p.error[t] > target) && p.reliable[t]) continue;
        // Passes the tile still needs if its error keeps falling as 1/n, at most as many as
        // it has (the estimate is noisy) and at least one.
        double more = std::ceil(double(p.merged[t]) * (p.error[t] / target - 1.0));
        uint32_t k = uint32_t(std::clamp(more, 1.0, double(p.merged[t])));
        k = std::min(k, nPasses - p.scheduled[t]);
        r.more.push_back({t, k, -std::max(p.error[t] / target, 1.0)});
    }
    return r;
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

bool Coordinator::assign(const std::string& workerId, std::string* leaseId, double* deadlineUnix,
                         v1::WorkUnit* wu) {
    if (!workers_.takesWork(workerId)) return false;
    Job* best = jobs_.pickFor(workerId, opts_.blocklistAfter);
    if (!best) return false;
    Job& j = *best;
    const uint32_t u = j.units.take();
    ++j.served;
    if (j.rec.state == v1::JOB_STATE_QUEUED)
        setState(j, v1::JOB_STATE_RUNNING, "first unit leased");

    Lease l;
    // Unguessable: whoever names a lease can complete or fail it.
    l.id = "l-" + randomHex(16);
    l.jobId = j.rec.id;
    l.workerId = workerId;
    l.unit = u;
    l.deadline = Clock::now() + opts_.leaseTtl;

    *leaseId = l.id;
    *deadlineUnix = farm::nowUnix() + double(opts_.leaseTtl.count()) / 1000.0;
    j.describeUnit(u, wu);
    spdlog::debug("job={} unit={} worker={} lease={} event=leased tile={} pass={}", j.rec.id, u,
                  workerId, l.id, wu->tile_index(), wu->pass());
    leases_.add(std::move(l));
    return true;
}

uint32_t Coordinator::grant(const std::string& workerId, uint32_t n, v1::LeaseWorkReply* out) {
    const size_t held = leases_.countOf(workerId);
    if (held >= kMaxLeasesPerWorker) return 0;
    n = uint32_t(std::min<size_t>({std::max(n, 1u), kMaxUnitsPerCall, kMaxLeasesPerWorker - held}));
    double deadline = 0;
    if (!assign(workerId, out->mutable_lease_id(), &deadline, out->mutable_unit())) {
        out->Clear();
        return 0;
    }
    out->set_has_work(true);
    out->set_deadline_unix(deadline);
    uint32_t given = 1;
    for (; given < n; ++given) {
        v1::LeasedUnit* more = out->add_more();
        if (!assign(workerId, more->mutable_lease_id(), &deadline, more->mutable_unit())) {
            out->mutable_more()->RemoveLast();
            break;
        }
        more->set_deadline_unix(deadline);
    }
    return given;
}

void Coordinator::release(const std::string& workerId,
                          const google::protobuf::RepeatedPtrField<std::string>& leaseIds) {
    bool any = false;
    for (const std::string& id : leaseIds) {
        const Lease* l = leases_.find(id);
        // Only its own: a worker must not void another's work.
        if (!l || l->workerId != workerId) continue;
        if (Job* j = jobs_.find(l->jobId); j && j->units.giveBack(l->unit)) any = true;
        spdlog::info("job={} unit={} worker={} lease={} event=released requeued", l->jobId, l->unit,
                     workerId, id);
        leases_.end(id, /*completed=*/false);
    }
    if (any) workCv_.notify_all();
}

void Coordinator::failUnit(Job& j, uint32_t u, const std::string& workerId,
                           const std::string& msg) {
    const int attempts = j.units.fail(u);
    ++j.rec.failedAttempts;
    int wf = ++j.rec.workerFailures[workerId];
    j.noteFailure(u, workerId, workers_.nameOf(workerId), msg);
    try {
        store_->saveUnitAttempts(j.rec.id, u, attempts);
    } catch (const std::exception& e) {
        storage_.failed("saving unit attempts of " + j.rec.id, e.what());
    }
    if (Worker* w = workers_.find(workerId)) ++w->failed;
    const auto [tileIdx, pass] = j.units.id(u);
    spdlog::warn("job={} unit={} worker={} event=unit-failed attempt={} error={}", j.rec.id, u,
                 workerId, attempts, msg);
    if (wf == opts_.blocklistAfter)
        spdlog::warn("job={} worker={} event=blocklisted failures={}", j.rec.id, workerId, wf);
    if (attempts >= opts_.maxAttempts) {
        j.rec.error = fmt::format(
            "unit {} (tile {}, pass {}) failed {} times; last error from "
            "worker {}: {}",
            u, tileIdx, pass, attempts, workerId, msg);
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
    } else if (wf >= opts_.blocklistAfter && !anyWorkerMayTake(j)) {
        // Its failures may be spread over several units (threads of one worker failing at
        // once), so that no unit reaches its own limit: without this the job would wait for
        // a worker that is not there.
        j.rec.error = fmt::format(
            "every online worker is blocklisted from the job (each failed {} times); last "
            "error from worker {} on unit {} (tile {}, pass {}): {}",
            opts_.blocklistAfter, workerId, u, tileIdx, pass, msg);
        revokeLeasesOf(j);
        setState(j, v1::JOB_STATE_FAILED, j.rec.error);
    } else {
        j.units.queue(u, j.units[u].key);
        persist(j);
        workCv_.notify_all();
    }
}

bool Coordinator::anyWorkerMayTake(const Job& j) const {
    for (const auto& [id, w] : workers_.all()) {
        if (!workers_.online(w) || !workers_.takesWork(id)) continue;
        auto f = j.rec.workerFailures.find(id);
        if (f == j.rec.workerFailures.end() || f->second < opts_.blocklistAfter) return true;
    }
    return false;
}

std::string Coordinator::rateKey(const v1::JobSpec& s) {
    return s.manifest().scene().digest().sha256() + "/" + s.integrator();
}

void Coordinator::noteUnitTime(const Job& j, uint32_t unit, double seconds) {
    const double samples =
        double(j.units.tileOf(unit).area()) * double(j.units.passOf(unit).count());
    unitRates_.note(rateKey(j.rec.spec), samples, seconds);
}

void Coordinator::refine(Job& j, uint32_t tile) {
    // Only this tile's own pixels changed much; its neighbours' estimates move a little with
    // its border splats and are refreshed at their own next merge.
    const Rect& r = j.units.tiles()[tile];
    j.units.setTileError(tile, j.estimator.tileRelMSE(r), j.estimator.reliable(r));
    scheduleRefinement(j);
}

void Coordinator::scheduleRefinement(Job& j) {
    const Refinement plan = j.units.refine(j.rec.spec.target_error());
    if (!plan.ready) return;
    j.errorEstimate = plan.imageError;
    workCv_.notify_all();
}

}  // namespace tessera::coord
