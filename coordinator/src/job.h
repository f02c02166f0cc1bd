// A job as the coordinator holds it: its record, its units (unit_book.h), the merge buffers
// and the error estimate, the journal and checkpoint state, the convergence log (its events
// are JobEvents', job_events.h). The farm's lock covers every field; what the job can say of itself
// without the rest of the coordinator (its image, contract, header, views) are its methods.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "guide_training.h"
#include "job_log.h"
#include "journal.h"
#include "store.h"
#include "tessera/accumulator.h"
#include "tessera/image.h"
#include "tessera/job/job_image.h"
#include "tessera/job/unit_book.h"
#include "tessera/v1/client.pb.h"
#include "tessera/v1/worker.pb.h"
#include "tile_check.h"
#include "tile_estimates.h"

namespace tessera::coord {

// The job model (tessera/job/): how a job is cut into units and refined, shared with the
// local render.
using job::passesOf;
using job::Refinement;
using job::Unit;
using job::UnitBook;
using job::UnitId;
using job::UnitLayout;
using job::UnitState;

// How a job's spec cuts it into units.
UnitLayout unitLayoutOf(const v1::JobSpec& spec);

// One tile's progress, for the dashboard's heat map.
struct TileStat {
    Rect rect;
    uint64_t spp = 0;     // samples per pixel merged into the tile
    uint32_t passes = 0;  // passes merged into the tile
    double relMse = -1;   // estimated relMSE of the tile, -1 before two passes
};

struct Job {
    using Clock = std::chrono::steady_clock;

    JobRecord rec;
    uint64_t memoryBytes = 0;  // jobMemoryBytes(spec): counted against --max-memory
    uint64_t order = 0;        // submission order, for ties
    uint64_t served = 0;       // units handed out, for fairness between equal priorities
    UnitBook units;
    // A path_guided job's guide training (spec.has_guide()); null for other integrators. Its
    // units come before the image's (trains()).
    std::unique_ptr<GuideTraining> training;
    Clock::time_point startedSteady{};
    // Its render time: from its first lease (less what it had before a retry) to its last
    // merge, set then (renderEnded) or when it ends otherwise.
    double renderSeconds = 0;
    bool renderEnded = false;
    double errorEstimate = -1;
    // Whether errorEstimate can be trusted, from the estimator, set with it.
    v1::EstimateReliability estimateReliability = v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES;
    // The job's image (tessera/job/job_image.h): the merge buffer (its accumulator() is the
    // plain Σ w·L, Σ w) and beside it the relMSE without a reference, from the spread of
    // passes; that relMSE per tile, for a uniform job (built at the first imageEstimate(),
    // every tile stale).
    job::JobImage merged;
    TileEstimates estimates;
    // Durability of the merges (journal.h) and checkpoint state. A result is appended and
    // merged under the farm's lock and synced after it: `syncing` counts the calls whose
    // sync is under way (they hold the journal; a cancel may drop the job's pointer
    // meanwhile), and the job's files stay while any is.
    std::shared_ptr<Journal> journal;
    std::shared_ptr<std::atomic<uint32_t>> syncing = std::make_shared<std::atomic<uint32_t>>(0);
    Clock::time_point lastCheckpoint{};
    uint32_t mergedSinceCheckpoint = 0;
    bool checkpointing = false;
    bool filesLeft = false;  // ended, its files wait for a checkpoint or sync to finish
    // Every unit is merged but the result could not be written (the state folder failed):
    // retried once it can be written again.
    bool finishPending = false;
    bool writingResult = false;  // its final EXR and PNG (or final.bin) are being written
    // A done job's merge state, from its end until it is written to final.bin (what an
    // extension continues from).
    job::JobImage finalState;
    bool partialPending = false;    // its partial image is being written (keepPartial)
    bool allocatingBuffer = false;  // a result's call allocates the merge buffers now
    // For the unit list: the failed attempts of this run per unit, and the workers
    // that rendered units (names, indexed by Unit::by).
    std::map<uint32_t, std::vector<v1::UnitAttempt>> failures;
    std::vector<std::string> unitWorkers;
    // unitWorkers' positions by name, rebuilt by noteRendered whenever the two differ in size
    // (a restore or a rerun sets unitWorkers alone).
    std::unordered_map<std::string, uint16_t> unitWorkerIndex;
    // What the store has not been given yet (JobLifecycle::persist): units whose failures
    // changed, and the unit history (job_history.h), due when the job ends and at checkpoints.
    std::set<uint32_t> failuresUnsaved;
    bool historyUnsaved = false;
    // The convergence log, the workers' CPU seconds so far and the reference image
    // (width 0: none), for the true error of its rows.
    JobLog log;
    double cpuSeconds = 0;
    Image reference;

    // ---- Units of either kind: while it trains, only training units go out ----
    bool trains() const { return training && !training->done(); }
    bool hasPendingUnit() const { return trains() ? training->hasPending() : units.hasPending(); }
    uint32_t takeUnit() { return trains() ? training->take() : units.take(); }
    bool giveBackUnit(uint32_t u) {
        return GuideTraining::isTrainingUnit(u) ? training && training->giveBack(u)
                                                : units.giveBack(u);
    }
    // Paused: neither kind is handed out.
    void holdUnits(bool held) {
        units.hold(held);
        if (training) training->hold(held);
    }
    void stopAllUnits() {
        units.stopAll();
        if (training) training->stopAll();
    }
    // Starts its training when its integrator trains and it has none, or only what an end
    // left of one (a new, resumed, rerun or reopened job). Throws tessera::Error for a job that
    // cannot be trained.
    void startTraining();

    // ---- What the job knows of itself (job.cpp, job_view.cpp, exr_header.cpp) ----
    // Whether it holds merge buffers: allocated at its first merge, freed when it ends.
    bool hasBuffer() const { return merged.width() > 0; }
    const Accumulator& acc() const { return merged.accumulator(); }
    // The whole image's estimated relMSE (NaN before every pixel has two groups), rescanning
    // only the tiles merged into since the last call.
    double imageEstimate();
    // Whether the imageEstimate() just taken can be trusted.
    v1::EstimateReliability imageReliability() const;
    // The merged image. With tiles at different sample counts only the merge buffer's per-tile
    // normalisation keeps tile edges unbiased; a uniform job keeps the plain merge,
    // bit-identical to a local render.
    Image image() const;
    // What the unit's result must look like (tile_check.h).
    TileContract contract(uint32_t unit) const;
    // Render time so far: while running and not every unit merged, since it started; else
    // as it ended.
    double seconds(Clock::time_point now = Clock::now()) const;
    // Its header of an EXR; `partial`: what is merged so far.
    ExrAttributes metadata(bool partial) const;
    // What clients see of it; `storageError`: why the state folder fails, if it does.
    void describe(const std::string& storageError, v1::JobInfo* out) const;
    // Its next event, for `unit` (-1: none); the sequence number is set when it is logged
    // (JobEvents).
    v1::WatchJobReply event(v1::EventKind kind, const std::string& message,
                            const std::string& worker, int unit) const;
    std::vector<TileStat> tileStats() const;
    // What a worker needs to render unit `u`.
    void describeUnit(uint32_t u, v1::WorkUnit* out) const;
    // For the unit list: who rendered the unit and how long it took; a failed attempt (the
    // latest few per unit are kept).
    void noteRendered(uint32_t unit, const std::string& workerName, double seconds);
    void noteFailure(uint32_t unit, const std::string& workerId, const std::string& workerName,
                     const std::string& message);
};

}  // namespace tessera::coord
