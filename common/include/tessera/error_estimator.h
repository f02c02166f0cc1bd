// The error of a render without a reference. Independent estimates of the same image — sample
// passes, or with a randomised-QMC sampler whole replicates — spread around their mean by
// the error of the mean, so the spread estimates the variance of the merged image, and from
// it the relMSE the image would have against the converged one. Works tile by tile, like the
// farm's merge: add every (tile, pass) result once, in any order; tiles may have different
// numbers of passes and samples per pass.
//
// Groups. Passes are independent only where their samples are: WeightedTile::replicate
// says which sample blocks the sampler randomised independently (Sampler::replicate). Passes
// inside one block are summed into one group before the spread is taken; a pass of one or
// more whole blocks is a group of its own. (A pass that covers parts of two blocks is taken
// as a group of its own too; its correlation with the neighbouring passes is then ignored.)
//
// Per pixel p and channel, with group k contributing S_k = Σ w·L and W_k = Σ w from the
// samples of the pixel's own tile, the group estimate is x_k = S_k / W_k. Its variance falls
// as 1/W_k, Var(x_k) = c / W_k, so the weighted spread Q = Σ_k W_k (x_k − x')² =
// Σ S_k²/W_k − S'²/W' (x' = S'/W', S' = Σ S_k, W' = Σ W_k) has expectation c (P − 1) for P
// groups: c ≈ Q / (P − 1), an unbiased estimate. The merged pixel, with total weight W
// (which also holds the filter border splats of the neighbouring tiles), has variance c / W.
//
// Cross-fitting. relMSE divides the variance by μ² + 0.01, μ unknown. The groups alternate
// between two halves; each half's variance is divided by a denominator from the other half
// only, and the two are averaged. A denominator from the same samples as its numerator
// fails on heavy tails: a pixel that caught a rare bright sample (a caustic path) has a high
// mean and a high spread together, and its own mean shrinks its own relative error (on a
// glass sphere the estimate falls well below the truth). Across halves the two are independent. The
// two halves' estimates also tell how far the estimate can be trusted (reliable()). See
// docs/convergence.md.
//
// Tiles at different sample counts (target-error rendering): the merged pixel is the
// buffer's per-tile normalised merge (job/merge_buffer.h), whose variance is
// c · Σ_t W_t/n_t² / (Σ_t W_t/n_t)² (= c / W for equal counts).
//
// The estimator holds the statistics only; the merged image is the MergeBuffer beside it
// (job/job_image.h holds the two), which every query reads.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>
#include <vector>

#include "tessera/job/merge_buffer.h"
#include "tessera/rect.h"
#include "tessera/weighted_tile.h"

namespace tessera {

class ErrorEstimator {
public:
    using MergeBuffer = job::MergeBuffer;
    void reset(int width, int height);
    // Throws tessera::Error, changing nothing, when `t` cannot be added (a replicate size
    // that is not a power of two or 0).
    static void check(const WeightedTile& t);
    // One (tile, pass) result, checked and added to the buffer: only its `tile` pixels feed
    // the variance (the border pixels belong to other tiles, whose pass estimates they would
    // bias).
    void add(const WeightedTile& t);

    // Passes that reached pixel (x, y) of its own tile.
    uint32_t passes(int x, int y) const { return passes_[idx(x, y)]; }
    uint32_t minPasses(const Rect& r) const;
    // Independent groups (see above) that reached pixel (x, y) of its own tile.
    uint32_t groups(int x, int y) const;

    // Estimated variance of the merged value of channel c at (x, y); NaN with < 2 groups.
    double variance(const MergeBuffer& m, int x, int y, int c) const;
    // Expected (x − μ)² / (μ² + 0.01) of the pixel, mean over channels; NaN with < 2 groups
    // (cross-fitted from 2 groups and 32 samples per half on, from the pixel's own mean
    // below that).
    double pixelRelMSE(const MergeBuffer& m, int x, int y) const;
    // Mean of pixelRelMSE over the rectangle (clipped to the image), i.e. the expected
    // compareImages relMSE of that part; NaN if any pixel of it has < 2 groups.
    double tileRelMSE(const MergeBuffer& m, const Rect& r) const;

    // Whether the estimate of the rectangle can be trusted: at least 2 groups per half
    // everywhere (or, with 32 samples per half, neighbour denominators: RegionEstimate), the
    // two halves' estimates agree, and the estimate from the pixels' own
    // means (biased low by heavy tails; shown below 32 samples per half) agrees with the
    // cross-fitted one (which leans high where a half missed rare bright samples): within a
    // factor of 2 below 32 samples per half, of 3 from there on. See docs/convergence.md for
    // the bounds and what they were measured on. A target-error render must not stop on an
    // unreliable estimate.
    //
    // Why it holds or not: Reliable exactly when it holds; TooFewGroups while some pixel has
    // fewer than 2 groups per half (so also while there is no estimate at all) or, below 32
    // samples per half, the two estimates are apart; HalvesDisagree when the halves'
    // estimates differ by more than allowed or, from 32 samples per half, the two estimates
    // are apart (a few rare samples carry it).
    enum class Reliability { Reliable, TooFewGroups, HalvesDisagree };
    Reliability reliability(const MergeBuffer& m, const Rect& r) const;
    // The same from the two halves' estimates of a region (halfRelMSE, or the area-weighted
    // mean of its tiles' halfRelMSE), its shown estimate (tileRelMSE) and whether every pixel
    // of it is cross-fitted.
    static Reliability reliabilityOf(double halfA, double halfB, double shown, bool crossFitted);
    // The same where the shown estimate rests on neighbour denominators: the checkerboard's
    // halves agree within 20% of their sum, and the estimate from the pixels' own means is
    // within a factor of 2 of it; else a few rare samples carry it.
    static Reliability neighbourReliabilityOf(double checkerA, double checkerB, double own,
                                              double shown);
    // Whether every pixel of the rectangle has 32 samples per half (its estimate is then
    // cross-fitted).
    bool crossFitted(const Rect& r) const;
    // The mean over the rectangle of every pixel's estimate from its own mean (what tileRelMSE
    // shows below 32 samples per half); NaN if some pixel has < 2 groups.
    double ownRelMSE(const MergeBuffer& m, const Rect& r) const;
    // The estimates of the rectangle from each half's spread divided by the other half's
    // denominator (each scaled to the whole image's samples); both NaN where some pixel has
    // fewer than 2 groups per half. Their mean is tileRelMSE where every pixel is
    // cross-fitted.
    std::pair<double, double> halfRelMSE(const MergeBuffer& m, const Rect& r) const;

    // What the estimate says of a rectangle (clipped to the image), from one pass over its
    // pixels: tileRelMSE, halfRelMSE, ownRelMSE and crossFitted, the same values as each
    // query on its own.
    //
    // Where a half of some pixel has one group only (a randomised-QMC sampler's first two
    // replicates) but 32 samples per half, the pixel's estimate divides its spread by a
    // denominator from its neighbours' means (pixelNeighbourRelMSE), and the region's halves
    // are its checkerboard's two colours of pixels (`checker`); `everywhere` says every
    // pixel had a cross-fitted or a neighbour estimate.
    struct RegionEstimate {
        double relMSE = 0;
        std::pair<double, double> halves;
        double own = 0;
        bool crossFitted = false;
        std::pair<double, double> checker;
        bool everywhere = false;
        Reliability reliability() const {
            if (!std::isnan(halves.first) && !std::isnan(halves.second))
                return reliabilityOf(halves.first, halves.second, own, crossFitted);
            if (!everywhere) return Reliability::TooFewGroups;
            return neighbourReliabilityOf(checker.first, checker.second, own, relMSE);
        }
        // The area-weighted mean of regions' estimates (the image's from its tiles').
        static RegionEstimate mean(const std::vector<RegionEstimate>& parts,
                                   const std::vector<double>& areas);
    };
    RegionEstimate regionEstimate(const MergeBuffer& m, const Rect& r) const;

    // A group still collecting passes: those inside one sampler block, until the block is
    // complete. Per pixel of the tile: its Σ S (RGB), Σ W.
    struct OpenGroup {
        uint64_t samples = 0;  // per pixel, of the block's
        uint32_t half = 0;
        std::vector<double> sums;
    };
    // A tile's groups: passes without a sample range seen (for their half) and the open
    // ones by block index.
    struct TileGroups {
        Rect tile;
        uint64_t standalone = 0;
        std::map<uint64_t, OpenGroup> open;
    };
    // The state, for checkpoints (job_image.h).
    std::vector<double>& own() { return own_; }
    std::vector<uint32_t>& passCounts() { return passes_; }
    std::vector<uint32_t>& groupCounts() { return groups_; }
    const std::vector<double>& own() const { return own_; }
    const std::vector<uint32_t>& passCounts() const { return passes_; }
    const std::vector<uint32_t>& groupCounts() const { return groups_; }
    // Of the tile at `tile`'s origin (a default one before its first pass).
    const TileGroups& groupsOf(const Rect& tile) const;
    TileGroups& groupsOf(const Rect& tile) { return tiles_[{tile.x0, tile.y0}]; }

private:
    size_t idx(int x, int y) const { return size_t(y) * size_t(width_) + size_t(x); }
    Rect image() const { return Rect{0, 0, width_, height_}; }
    // Adds one pass's own-tile sums (s, w at pixel i) to a group in `half` whose sums so
    // far are g (nullptr: a new group).
    void addToGroup(size_t i, uint32_t half, const float* s, uint32_t count, double* g);
    // A pixel's estimates, in one pass over its statistics: from each half's spread divided
    // by the other half's denominator (`halves` false when a half has < 2 groups), and from
    // its own mean (NaN with < 2 groups).
    struct PixelEstimate {
        bool halves = false;
        double fromA = 0, fromB = 0;
        double own = std::numeric_limits<double>::quiet_NaN();
    };
    PixelEstimate pixelEstimate(const MergeBuffer& m, int x, int y) const;
    // The estimated variance of each channel's merged value at pixel i, of normalised sums n
    // (MergeBuffer::normalised); the pixel has at least 2 groups.
    void variances(size_t i, const double* n, double v[3]) const;
    // The pixel's estimate from each half's spread divided by the other half's denominator;
    // false when a half has < 2 groups.
    bool pixelHalves(const MergeBuffer& m, int x, int y, double& fromA, double& fromB) const;
    bool crossFitted(int x, int y) const;
    double pixelOwnRelMSE(const MergeBuffer& m, int x, int y) const;
    // Whether the pixel's estimate takes neighbour denominators: 32 samples per half, at
    // least one group in each, fewer than two in one.
    bool neighbourFitted(int x, int y) const;
    // The pixel's spread over (μ² + 0.01), μ the mean of its 8 neighbours' means (those in
    // the image), which its own samples do not bias.
    double pixelNeighbourRelMSE(const MergeBuffer& m, int x, int y) const;
    int width_ = 0, height_ = 0;
    std::map<std::pair<int, int>, TileGroups> tiles_;  // by tile origin
    // Per pixel and half: own-tile Σ S_k (RGB), Σ W_k, Σ S_k²/W_k (RGB) over its groups, and
    // its camera samples.
    std::vector<double> own_;
    std::vector<uint32_t> passes_;
    std::vector<uint32_t> groups_;  // per pixel and half
};

// What a user reads beside an estimate that is not reliable: why ("" when it is).
const char* reliabilityNote(ErrorEstimator::Reliability r);

}  // namespace tessera
