// The training of a path_guided job's guide across the farm (docs/guiding.md, "On a farm").
// Training runs in iterations before the image. Every unit of an iteration is one tile at that
// iteration's samples per pixel, rendered from the training seed with the same frozen guide;
// it returns what its paths recorded instead of a tile. The coordinator adds the statistics of
// every unit once (integer sums: the same for any order, split or retry), learns the next
// guide from them when the last unit is in (with the farm's lock released: nothing changes
// a complete iteration's statistics), and ships it as a content-addressed blob with the
// next iteration's leases. The image's units then render with the last guide.
//
// Nothing of it is journaled: the guide is a function of the scene, the seed and the
// schedule, so a coordinator that restarts trains again and learns the same guide, and the
// image units merged before the restart stay valid.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "scene_facts.h"
#include "tessera/digest.h"
#include "tessera/job/unit_book.h"
#include "tessera/render/guiding/guide_config.h"
#include "tessera/render/guiding/sd_tree.h"
#include "tessera/v1/client.pb.h"
#include "tessera/v1/worker.pb.h"

namespace tessera::coord {

// The training facts of a job's integrator: none (*out reset) for integrators that do not
// train. `overrideType`: the job's integrator override (it takes its defaults, as the
// renderer's parser does). Empty when read, else "FILE:LINE: what is wrong".
std::string guideFactsOf(const SceneIntegrator& in, const std::string& overrideType,
                         const std::string& file, std::optional<v1::GuideFacts>* out);

class GuideTraining {
public:
    // Training units are numbered apart from the image's: the top bit set, then the
    // iteration, then the tile.
    static constexpr uint32_t kTrainingBit = 0x80000000u;
    static constexpr int kTileBits = 22;
    static constexpr uint32_t kMaxTiles = 1u << kTileBits;
    static constexpr uint32_t kMaxIterations = 1u << (31 - kTileBits);
    static bool isTrainingUnit(uint32_t u) { return (u & kTrainingBit) != 0; }

    // Throws tessera::Error for a job it cannot train (too many tiles or iterations).
    GuideTraining(const v1::GuideFacts& facts, const job::UnitLayout& image);

    // ---- Progress ----
    // Iterations planned (fewer once the training ended because its guide did not pay).
    uint32_t iterations() const { return uint32_t(schedule_.size()); }
    // The training ended because the guide did not pay: the image renders without one.
    bool guideLeftOut() const { return leftOut_; }
    uint32_t iterationsDone() const { return iteration_; }
    bool done() const { return iteration_ >= schedule_.size(); }
    // CPU seconds its units took (the workers' word, bounded like the image's), and the job's
    // render time when the last iteration was learnt (< 0: not yet): the convergence log's
    // training_seconds.
    double cpuSeconds = 0;
    double seconds = -1;

    // ---- Scheduling (the current iteration's units, as UnitBook's) ----
    bool hasPending() const { return !done() && book_.hasPending(); }
    uint32_t take() { return unitOf(book_.take()); }
    // False when `u` is not a leased unit of the current iteration.
    bool giveBack(uint32_t u);
    // A failed attempt; returns the unit's attempts (0 for a unit of an earlier iteration).
    int fail(uint32_t u);
    void queue(uint32_t u);
    void stopAll() { book_.stopAll(); }
    void hold(bool held) { book_.hold(held); }
    int attempts(uint32_t u) const;
    // Whether `u` is a unit of the current iteration.
    bool current(uint32_t u) const;
    // The tile and iteration of unit `u`.
    uint32_t tileOf(uint32_t u) const { return u & (kMaxTiles - 1); }
    uint32_t iterationOf(uint32_t u) const { return (u & ~kTrainingBit) >> kTileBits; }

    // ---- Units ----
    // What a worker needs beyond the job's fields to render training unit `u`.
    void describeUnit(uint32_t u, v1::WorkUnit* out) const;
    // The guide image units render with (after training).
    void describeImageUnit(v1::WorkUnit* out) const;

    // A unit's statistics. Duplicate: the unit is not leased in the current iteration (merged
    // already, or an iteration that is over): dropped. Refused: *why says what is wrong with
    // them; nothing is added and the unit stays leased (the caller fails the attempt).
    // Taken: added; *complete when they were the iteration's last (the next guide is then to
    // be learnt: beginLearning).
    enum class Outcome { Taken, Duplicate, Refused };
    Outcome accept(uint32_t u, std::string_view bytes, std::string* why, bool* complete);

    // ---- Learning, without the farm's lock ----
    // What learning the next guide needs. Once the iteration is complete nothing changes its
    // statistics, so learnGuide may run while the lock is released.
    struct Learning {
        std::shared_ptr<const GuideStats> stats;
        double spp = 0;
        GuideConfig config;
        uint32_t iteration = 0;
        uint32_t planned = 0;  // the schedule's iterations
    };
    // kept false: the guide did not pay (keepsGuide), no guide was learnt, and the training
    // ends. gain: what the iteration's statistics said the guide cuts (1 - momentRatio).
    struct Learnt {
        bool kept = true;
        double gain = 0;
        std::unique_ptr<Guide> guide;
        std::shared_ptr<const std::string> bytes;
        Digest digest;
    };
    // The learning due, once: none when the iteration is not complete or is being learnt.
    std::optional<Learning> beginLearning();
    static Learnt learnGuide(const Learning& l);
    // Installs what was learnt and begins the next iteration; false (nothing done) when the
    // training has moved on or was released meanwhile.
    bool install(const Learning& l, Learnt learnt);

    // ---- The guide ----
    // The blob of the current guide, or of the one before it (a worker may still be fetching
    // it for a unit of the iteration that just ended); null for any other digest.
    std::shared_ptr<const std::string> blob(const Digest& d) const;
    // Bytes of the current guide's blob (0 before the first is learnt), and of the statistics
    // the last learnt iteration's units sent.
    uint64_t guideBytes() const { return guideBytes_; }
    uint64_t statsBytes() const { return lastStatsBytes_; }
    // The job ended: the guide, its blobs and the statistics are freed; the counts stay.
    void release();
    bool released() const { return released_; }

private:
    uint32_t unitOf(uint32_t local) const {
        return kTrainingBit | (iteration_ << kTileBits) | local;
    }
    // The current iteration's units (one per tile) and statistics.
    void beginIteration();

    GuideConfig config_;
    job::UnitLayout image_;
    std::vector<uint64_t> schedule_;  // samples per pixel of each iteration
    uint32_t iteration_ = 0;
    uint64_t firstSample_ = 0;  // the current iteration's first sample index
    job::UnitBook book_;
    std::unique_ptr<Guide> guide_;
    std::shared_ptr<GuideStats> stats_;
    bool complete_ = false, learning_ = false;  // the iteration's units are all in; being learnt
    Digest digest_, previousDigest_;            // digest_.size 0: the first iteration's guide
    std::shared_ptr<const std::string> current_, previous_;
    uint64_t guideBytes_ = 0;
    uint64_t statsBytes_ = 0, lastStatsBytes_ = 0;  // the iteration's so far; the last one's
    bool released_ = false;
    bool leftOut_ = false;
};

}  // namespace tessera::coord
