// One job's units and where each stands: the job model, which the farm's coordinator and a
// local render (tessera/render/render/job_render.h) both drive. A job is cut into
// tiles and passes (unit_id.h); its units wait in a pending set ordered by a key, go out on
// leases, are merged once, and are counted per pass and (target-error jobs) per tile. The
// book knows nothing of leases, workers, RPCs, threads or files: the coordinator applies its
// transitions under its lock, a local render under its own, and the invariants are tested
// on their own.
#pragma once

#include <cstdint>
#include <set>
#include <utility>
#include <vector>

#include "tessera/job/refinement.h"
#include "tessera/job/unit_id.h"
#include "tessera/tiling.h"

namespace tessera::job {

// Merging: its journal record is being synced; the result is not acknowledged yet.
enum class UnitState { Pending, Leased, Merging, Done };

struct Unit {
    UnitState state = UnitState::Pending;
    int attempts = 0;   // failed attempts
    double key = 0;     // order in the pending set: lower first, then by unit index
    uint16_t by = 0;    // who rendered it: an index + 1 into the job's list of workers
    float seconds = 0;  // render time the worker reported
};

// How a job is cut, from its spec.
struct UnitLayout {
    int64_t width = 0, height = 0, tileSize = 0;
    uint64_t spp = 0, passSpp = 0;  // passSpp 0: the default split (makePasses)
    bool adaptive = false;          // a target-error job: tiles get passes as they need them
    uint32_t minPasses = 0;         // what the client asked for (0: the default, 4)
    // The spp before each extension (JobSpec.earlier_spp): the passes cut each range apart.
    std::vector<uint64_t> earlierSpp;
};

// The passes of a layout: makePasses(spp, passSpp) for a job never extended; else each range
// [0, earlierSpp[0]), ..., [earlierSpp.back(), spp) cut into passes of passSpp.
std::vector<SampleRange> passesOf(const UnitLayout& layout);

class UnitBook {
public:
    UnitBook() = default;
    // Throws tessera::Error when the layout is invalid or has more than `maxUnits` units;
    // counted before anything is allocated, so a huge image in tiny tiles is refused cheaply.
    UnitBook(const UnitLayout& layout, uint64_t maxUnits);

    // ---- Shape ----
    size_t size() const { return units_.size(); }
    uint32_t tileCount() const { return uint32_t(tiles_.size()); }
    uint32_t passCount() const { return uint32_t(passes_.size()); }
    const std::vector<Rect>& tiles() const { return tiles_; }
    const std::vector<SampleRange>& passes() const { return passes_; }
    UnitId id(uint32_t u) const { return UnitId::of(u, tileCount()); }
    uint32_t index(UnitId id) const { return id.index(tileCount()); }
    const Rect& tileOf(uint32_t u) const { return tiles_[id(u).tile]; }
    const SampleRange& passOf(uint32_t u) const { return passes_[id(u).pass]; }
    const Unit& operator[](uint32_t u) const { return units_[u]; }
    bool adaptive() const { return adaptive_; }
    uint32_t minPasses() const { return minPasses_; }

    // ---- Progress ----
    uint32_t done() const { return done_; }
    uint32_t leased() const { return leased_; }
    size_t pendingCount() const { return pending_.size(); }
    // Whether a unit may be taken: one waits and the job is not held (paused).
    bool hasPending() const { return !pending_.empty() && !held_; }
    // Nothing waits and nothing is out: every scheduled unit is merged or being merged.
    bool drained() const { return pending_.empty() && leased_ == 0; }
    // Passes complete over every tile, in order: the samples every pixel has at least
    // (of a uniform job; see sppMin for a target-error job).
    uint32_t passesDone() const { return passesDone_; }
    uint64_t sppReached() const { return passesDone_ ? passes_[passesDone_ - 1].end : 0; }
    // The samples per pixel of the least and the most refined tile (uniform jobs: both are
    // sppReached()).
    uint64_t sppMin() const;
    uint64_t sppMax() const;
    // Samples per pixel and passes merged into tile `t`.
    uint64_t tileSpp(uint32_t t, uint32_t* passes = nullptr) const;
    // Whether the unit is part of the job's plan yet: a target-error job's passes beyond
    // what its tile was given are not.
    bool scheduled(uint32_t u) const;

    // ---- Scheduling ----
    // Queues what a fresh job renders first: every unit of a uniform job, the minimum passes
    // of every tile of a target-error job.
    void scheduleInitial();
    // Starts over: the same layout, every unit pending again without attempts.
    void restart();
    // A paused job is held: its queue stays as it is but hands nothing out (hasPending is
    // false, so the scheduler skips it and never finds it without a taker).
    void hold(bool held) { held_ = held; }
    bool held() const { return held_; }
    // The same tiles with more passes (`layout` a later one of the same job: its passes begin
    // with this book's). Units keep their indices and states; the new ones are pending, and
    // queued at once for a uniform job; a target-error job's tiles get the minimum passes the
    // new count asks for, the rest comes from refine(). Throws tessera::Error when the layout
    // does not continue this one or has more than `maxUnits` units.
    void extend(const UnitLayout& layout, uint64_t maxUnits);
    // The first pending unit by (key, index), now leased.
    uint32_t take();
    // The unit take() would return next (with one pending).
    uint32_t front() const { return pending_.begin()->second; }
    // A pending unit in order `key` (which it keeps for later requeues).
    void queue(uint32_t u, double key);
    // A leased unit back in the queue at its key (its lease expired, was released or its
    // worker left); false if it was not leased.
    bool giveBack(uint32_t u);
    // Every leased unit back to pending and the queue emptied: the job stops handing out.
    void stopAll();
    // A leased unit's attempt failed: no longer out, one more attempt; the caller queues it
    // again or fails the job. Returns its attempts.
    int fail(uint32_t u);
    void setAttempts(uint32_t u, int attempts) { units_[u].attempts = attempts; }
    // Units with failed attempts.
    std::vector<uint32_t> attempted() const;

    // ---- Merging ----
    // A leased unit's result arrived: it is no longer out. True when it is to be merged (now
    // Merging); false when it is merged or being merged already (a duplicate).
    bool beginMerge(uint32_t u);
    // The result could not be recorded: back to the queue, or (`requeue` false: the job
    // ended meanwhile) only no longer merging.
    void abortMerge(uint32_t u, bool requeue);
    // The result could not be recorded but its lease is still held: leased again, so that
    // the worker's resent result is taken.
    void resumeLease(uint32_t u);
    // Merged. Returns whether a leading pass completed with it.
    bool finishMerge(uint32_t u);
    void renderedBy(uint32_t u, uint16_t by, float seconds) {
        units_[u].by = by;
        units_[u].seconds = seconds;
    }

    // ---- Recovery ----
    // Marks a unit merged (from a checkpoint or journal); counters follow with recount().
    void markMerged(uint32_t u) { units_[u].state = UnitState::Done; }
    // Counters, passes and per-tile progress from the merged set, and the queue: every unit
    // not merged of a uniform job; of a target-error job every tile gets back the passes it
    // was given below its highest merged one (units in flight at a crash) and at least its
    // minimum. Tile errors are then the caller's (setTileError) before it plans refinement.
    void rebuildAfterRecovery();
    // An ended job as it was (job_history.h): each unit merged or not, and of a target-error
    // job each tile's plan (passes scheduled, error and whether it was trusted). Counters
    // follow; nothing is queued.
    void restoreEnded(const std::vector<uint8_t>& merged, const std::vector<uint32_t>& scheduled,
                      const std::vector<double>& tileErrors, const std::vector<uint8_t>& reliable);

    // ---- Target-error jobs ----
    // Tile `t`'s estimate as of its last merge, and whether it can be trusted yet.
    void setTileError(uint32_t t, double relMse, bool reliable);
    double tileError(uint32_t t) const { return t < tileError_.size() ? tileError_[t] : -1.0; }
    bool tileReliable(uint32_t t) const { return t < tileReliable_.size() && tileReliable_[t]; }
    // Passes of tile `t` that are part of the plan (a target-error job; else every pass).
    uint32_t tileScheduled(uint32_t t) const {
        return t < tileScheduled_.size() ? tileScheduled_[t] : passCount();
    }
    bool hasTileErrors() const { return !tileError_.empty(); }
    // Which tiles get more passes toward `target` (planRefinement), queued at once; the
    // plan says the image's error. Nothing is queued before every tile has its minimum.
    Refinement refine(double target);

private:
    // done_, passesDone_ and the per-pass and per-tile merged counts from the units' states;
    // every unit not merged is made pending (not queued).
    void recount();

    UnitLayout layout_;
    std::vector<Rect> tiles_;
    std::vector<SampleRange> passes_;
    std::vector<Unit> units_;  // index = pass * tiles + tile
    // (key, unit): uniform jobs use key 0, so pass-major order falls out of the index order;
    // target-error jobs give refinement passes key −(error / target), worst first.
    std::set<std::pair<double, uint32_t>> pending_;
    std::vector<uint32_t> passDone_;
    uint32_t done_ = 0, leased_ = 0, passesDone_ = 0;
    bool adaptive_ = false, held_ = false;
    uint32_t minPasses_ = 0;
    // Target-error jobs: passes scheduled and merged per tile, each tile's estimated relMSE
    // as of its last merge and whether that estimate can be trusted yet.
    std::vector<uint32_t> tileScheduled_, tileMerged_;
    std::vector<double> tileError_;
    std::vector<uint8_t> tileReliable_;
};

}  // namespace tessera::job
