#include "job.h"

#include <algorithm>
#include <cmath>

#include "tessera/farm/common.h"
#include "tessera/farm/json.h"

namespace tessera::coord {

UnitLayout unitLayoutOf(const v1::JobSpec& spec) {
    UnitLayout l;
    l.width = spec.width();
    l.height = spec.height();
    l.tileSize = spec.tile_size();
    l.spp = spec.spp();
    l.passSpp = spec.pass_spp();
    l.adaptive = spec.target_error() > 0;
    l.minPasses = spec.min_passes();
    l.earlierSpp.assign(spec.earlier_spp().begin(), spec.earlier_spp().end());
    return l;
}

Image Job::image() const { return units.adaptive() ? merged.resolve() : acc().resolve(); }

double Job::imageEstimate() {
    if (estimates.empty())
        estimates = TileEstimates(units.tiles(), int(rec.spec.width()), int(rec.spec.tile_size()));
    return estimates.image(merged);
}

v1::EstimateReliability Job::imageReliability() const {
    return farm::toProto(estimates.reliability());
}

TileContract Job::contract(uint32_t unit) const {
    const auto& spec = rec.spec;
    TileContract c;
    c.tile = units.tileOf(unit);
    c.imageWidth = spec.width();
    c.imageHeight = spec.height();
    c.sampleBegin = units.passOf(unit).begin;
    c.sampleEnd = units.passOf(unit).end;
    if (spec.has_filter()) {
        c.region = regionOf(c.tile, spec.filter().border(), c.imageWidth, c.imageHeight);
        c.weightsKnown = true;
        c.weightMin = spec.filter().weight_min();
        c.weightMax = spec.filter().weight_max();
        c.importance = spec.filter().importance();
    } else if (hasBuffer()) {
        // Without the filter's facts, a tile's results must at least agree with each other.
        c.region = merged.regionOf(c.tile);
    }
    return c;
}

double Job::seconds(Clock::time_point now) const {
    if (rec.state == v1::JOB_STATE_RUNNING && !renderEnded)
        return std::chrono::duration<double>(now - startedSteady).count();
    return renderSeconds;
}

void Job::describe(const std::string& storageError, v1::JobInfo* o) const {
    const auto& s = rec.spec;
    o->set_job_id(rec.id);
    o->set_name(s.name());
    o->set_state(rec.state);
    o->set_priority(s.priority());
    o->set_width(s.width());
    o->set_height(s.height());
    o->set_spp(s.spp());
    o->set_seed(s.seed());
    o->set_tile_size(s.tile_size());
    o->set_tiles(units.tileCount());
    o->set_passes(units.passCount());
    o->set_units_total(uint32_t(units.size()));
    o->set_units_done(units.done());
    o->set_units_leased(units.leased());
    o->set_passes_done(units.passesDone());
    o->set_spp_reached(units.sppReached());
    o->set_error(rec.error);
    o->set_duplicates_dropped(rec.duplicates);
    o->set_failed_attempts(rec.failedAttempts);
    // A finished job's buffer is gone (and a queued one has none yet): the record keeps the
    // totals.
    const bool buffer = hasBuffer();
    o->set_invalid_samples(buffer ? acc().invalidSamples() : rec.invalidSamples);
    o->set_error_estimate(errorEstimate);
    o->set_error_estimate_reliability(estimateReliability);
    o->set_target_error(s.target_error());
    o->set_samples_total(buffer ? acc().totalSamples() : rec.samplesTotal);
    o->set_spp_max_reached(units.sppMax());
    o->set_submitted_unix(rec.submittedUnix);
    o->set_started_unix(rec.startedUnix);
    o->set_finished_unix(rec.finishedUnix);
    o->set_render_seconds(seconds());
    o->set_integrator_name(s.integrator_name());
    if (!farm::isTerminal(rec.state)) o->set_storage_error(storageError);
    if (training) {
        o->set_training_iterations(training->iterations());
        o->set_training_iterations_done(training->iterationsDone());
        o->set_training_cpu_seconds(training->cpuSeconds);
        o->set_training_guide_left_out(training->guideLeftOut());
    }
}

v1::WatchJobReply Job::event(v1::EventKind kind, const std::string& message,
                             const std::string& worker, int unit) const {
    v1::WatchJobReply e;
    e.set_kind(kind);
    e.set_state(rec.state);
    if (unit >= 0 && !GuideTraining::isTrainingUnit(uint32_t(unit))) {
        const UnitId id = units.id(uint32_t(unit));
        e.set_pass(id.pass);
        e.set_tile(id.tile);
    }
    e.set_units_done(units.done());
    e.set_units_total(uint32_t(units.size()));
    e.set_spp_reached(units.sppReached());
    e.set_error_estimate(errorEstimate);
    e.set_error_estimate_reliability(estimateReliability);
    e.set_message(message);
    e.set_time_unix(farm::nowUnix());
    e.set_worker(worker);
    return e;
}

void Job::startTraining() {
    if (rec.spec.has_guide() && (!training || training->released()))
        training = std::make_unique<GuideTraining>(rec.spec.guide(), unitLayoutOf(rec.spec));
}

void Job::describeUnit(uint32_t u, v1::WorkUnit* wu) const {
    const v1::JobSpec& s = rec.spec;
    wu->set_job_id(rec.id);
    if (GuideTraining::isTrainingUnit(u)) {
        training->describeUnit(u, wu);
    } else {
        const auto [tile, pass] = units.id(u);
        wu->set_unit(u);
        wu->set_tile_index(tile);
        wu->set_pass(pass);
        farm::toProto(units.tiles()[tile], wu->mutable_tile());
        wu->set_sample_begin(units.passes()[pass].begin);
        wu->set_sample_end(units.passes()[pass].end);
        if (training) training->describeImageUnit(wu);
    }
    wu->set_seed(s.seed());
    *wu->mutable_manifest() = s.manifest();
    wu->set_integrator(s.integrator());
    wu->set_sampler(s.sampler());
    wu->set_camera_convention(s.camera_convention());
    wu->set_width(s.width());
    wu->set_height(s.height());
}

std::vector<TileStat> Job::tileStats() const {
    std::vector<TileStat> out;
    const uint32_t nTiles = units.tileCount();
    out.reserve(nTiles);
    for (uint32_t ti = 0; ti < nTiles; ++ti) {
        const Rect& r = units.tiles()[ti];
        TileStat t;
        t.rect = r;
        t.spp = units.tileSpp(ti, &t.passes);
        if (t.passes >= 2) {
            // A done job's estimator is freed: target-error jobs still have each tile's last
            // estimate, uniform ones only the image's.
            double e = hasBuffer()             ? merged.tileRelMSE(r)
                       : units.hasTileErrors() ? units.tileError(ti)
                                               : NAN;
            t.relMse = std::isfinite(e) ? e : -1.0;
        }
        out.push_back(t);
    }
    return out;
}

void Job::noteRendered(uint32_t unit, const std::string& name, double secs) {
    if (unitWorkerIndex.size() != unitWorkers.size()) {
        unitWorkerIndex.clear();
        for (size_t i = 0; i < unitWorkers.size(); ++i)
            unitWorkerIndex.try_emplace(unitWorkers[i], uint16_t(i));
    }
    auto it = unitWorkerIndex.find(name);
    if (it == unitWorkerIndex.end()) {
        // A job rendered by more workers than this names none beyond them: Unit::by is small.
        if (unitWorkers.size() >= 65535) return;
        it = unitWorkerIndex.emplace(name, uint16_t(unitWorkers.size())).first;
        unitWorkers.push_back(name);
    }
    units.renderedBy(unit, uint16_t(it->second + 1),
                     std::isfinite(secs) && secs > 0 ? float(secs) : 0.0f);
}

void Job::noteFailure(uint32_t unit, const std::string& workerId, const std::string& name,
                      const std::string& message) {
    v1::UnitAttempt a;
    a.set_worker_id(workerId);
    a.set_worker(name);
    a.set_error(message);
    a.set_time_unix(farm::nowUnix());
    auto& v = failures[unit];
    v.push_back(std::move(a));
    failuresUnsaved.insert(unit);
    // The attempt count is what limits a unit; of its errors the latest few tell the story.
    constexpr size_t kKeep = 10;
    if (v.size() > kKeep) v.erase(v.begin(), v.end() - kKeep);
}

}  // namespace tessera::coord
