// The guide of the guided path tracer (path_guided): an SD-tree after Müller, Gross and
// Novák, "Practical Path Guiding for Efficient Light-Transport Simulation" (EGSR 2017).
//
// A binary tree over a cube around the points paths recorded at (the spatial tree, splitting
// x, y, z in turn) holds in each leaf a quadtree over the sphere of directions (the directional
// tree). The sphere is mapped to the unit square by (cos theta, phi), which preserves area, so a
// cell's share of the square is its share of the sphere. A cell holds how much radiance arrives at
// the leaf's points from its directions.
//
// Training runs in iterations. While one renders, its Guide is frozen: paths sample
// directions from it and record what they find into GuideStats, whose directional cells are
// already refined for the next iteration. learn() then turns the statistics into the next
// Guide, splitting the spatial leaves that saw many records, and GuideStats::next() lays out
// the cells that Guide's iteration records into. The first guide (Guide::first()) has no
// cube yet: its statistics keep the bounds of the points they record, and learn() puts the
// cube around them. So nothing here needs the scene, and a farm's coordinator, which adds the
// units' statistics (guide_wire.h) and learns, runs this code alone.
//
// Statistics are sums of fixed-point integers (128 bits per cell), so they do not depend on
// the order in which paths record: the same samples give the same guide for any split of the
// work, any number of threads and any merge order. Values are rounded to 2^-32 and clamped
// at 2^52; that only shapes the guide, never the image's expectation, since the
// image divides by the density the guide actually sampled with.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <iterator>
#include <memory>
#include <string_view>
#include <vector>

#include "tessera/render/core/vector.h"

namespace tessera {

// The BSDF fractions a leaf may learn: the share of directions its vertices draw from the
// BSDF rather than the guide.
inline constexpr float kBsdfFractions[] = {0.1f, 0.3f, 0.5f, 0.7f, 0.9f, 1.0f};
inline constexpr int kFractions = int(std::size(kBsdfFractions));

// How the guide refines, and its bound in memory.
struct GuideParams {
    // A spatial leaf splits when its records in one iteration pass this times the square
    // root of a quarter of the iteration's samples per pixel (the authors' c, with their
    // passes of 4 spp).
    double spatialThreshold = 12000;
    // A directional cell splits when it holds more than this share of its tree's energy. The
    // float nearest 0.01, as path_guided's float parameter gives it (guide_config.h).
    double directionalThreshold = double(0.01f);
    int maxDirectionalDepth = 20;
    // The guide's size in bytes (spatial and directional nodes with their energies):
    // spatial leaves stop splitting, and directional trees refining, before it is passed.
    // The statistics an iteration records into take 3.5 times as much.
    size_t maxBytes = size_t(16) << 20;
};

// Where the sphere of directions meets the unit square, both ways.
Point2f directionToSquare(const Vector3f& d);
// atan2(y, x) in [-pi, pi], within a few ulp of libm's, for directionToSquare.
float guideAtan2(float y, float x);
Vector3f squareToDirection(Point2f p);

// The shape of an SD-tree, without its values.
struct SDLayout {
    struct SpaceNode {
        uint32_t child[2] = {0, 0};  // both 0: a leaf
        uint32_t leaf = 0;           // the leaf's number, for a leaf
        uint8_t axis = 0;
    };
    Point3f origin;
    float size = 0;                             // edge of the cube; 0: no cube yet
    std::vector<SpaceNode> space;               // the root first
    std::vector<uint32_t> leafRoot;             // per spatial leaf: its directional root
    std::vector<std::array<uint32_t, 4>> quad;  // per directional node: its children (0: a
                                                // leaf cell; a root is never a child)
    bool hasCube() const { return size > 0; }
    // The spatial leaf holding p (points outside the cube go to the nearest leaf; without a
    // cube, every point goes where the cube's corner would, leaf 0 of a guide that has one).
    uint32_t leafOf(const Point3f& p) const;
    // The directional node and quadrant whose cell holds square point p, from root `root`.
    void cellOf(uint32_t root, Point2f p, uint32_t& node, uint32_t& quadrant) const;
    size_t bytes() const;
};

class GuideStats;
class Guide;
Guide loadGuide(std::string_view bytes);

// A frozen guide: every directional node's four quadrants hold the energy under them.
class Guide {
public:
    // The first iteration's guide: one spatial leaf, one directional root, no energy and no
    // cube yet (learn() puts one around the points its statistics recorded). A leaf without
    // energy has no distribution (hasEnergy false): paths there sample the BSDF.
    static Guide first();

    const SDLayout& layout() const { return layout_; }
    uint32_t leafOf(const Point3f& p) const { return layout_.leafOf(p); }
    bool hasEnergy(uint32_t leaf) const { return total_[leaf] > 0; }
    // Whether some leaf has energy: a guide without energy samples nothing but the BSDF.
    bool learnt() const { return learnt_; }
    // The BSDF fraction leaf `leaf` learnt (GuideStats::recordFraction), else `fallback`.
    float bsdfFraction(uint32_t leaf, float fallback) const {
        return fraction_[leaf] > 0 ? fraction_[leaf] : fallback;
    }
    // A direction from leaf `leaf`'s distribution (hasEnergy) and its solid-angle density
    // (pdf() of that direction).
    Vector3f sample(uint32_t leaf, Point2f u, float& pdf) const;
    // Solid-angle density of sample() choosing d (0 without energy).
    float pdf(uint32_t leaf, const Vector3f& d) const;
    size_t spatialLeaves() const { return layout_.leafRoot.size(); }
    size_t directionalNodes() const { return layout_.quad.size(); }
    size_t bytes() const;

    // The values, as stored: per directional node its quadrants' energies, per spatial leaf
    // its total and its learnt fraction (0: none).
    const std::vector<std::array<float, 4>>& energies() const { return energy_; }
    const std::vector<float>& totals() const { return total_; }
    const std::vector<float>& fractions() const { return fraction_; }

private:
    friend Guide learn(const GuideStats&, double, const GuideParams&);
    friend Guide loadGuide(std::string_view);
    friend class GuideStats;
    Guide() = default;
    SDLayout layout_;
    std::vector<std::array<float, 4>> energy_;  // per directional node
    std::vector<float> total_;                  // per spatial leaf
    std::vector<float> fraction_;               // per spatial leaf; 0: none learnt
    bool learnt_ = false;                       // some total_ above 0
    void setLearnt();
};

// A sum of non-negative values in 128-bit fixed point (resolution 2^-32), exact and the same
// in any order of additions, from any number of threads.
struct FixedSum {
    std::atomic<uint64_t> lo{0}, hi{0};
    void add(double value);       // clamped to [0, 2^52]; NaN adds nothing
    void add(const FixedSum& o);  // another sum, whole
    double value() const;
    bool isZero() const {
        return lo.load(std::memory_order_relaxed) == 0 && hi.load(std::memory_order_relaxed) == 0;
    }
};

struct StatsExpectation;

// What one iteration's paths record: per directional cell the sum of radiance / density of
// the directions recorded in it, per spatial leaf the number of records, and the bounds of
// the points recorded at. Each node takes 16 bytes of layout, 64 of sums and 32 of
// carried-over energy; each spatial leaf 104 more for its BSDF fraction.
class GuideStats {
public:
    // Cells refined from g's energies (cells with more than the threshold's share split);
    // spatial leaves and cube as g's. Each spatial leaf's directional nodes follow one another,
    // the leaves' in the order of the leaves.
    static std::unique_ptr<GuideStats> next(const Guide& g, const GuideParams& p);
    // Empty statistics laid out as `o`, without carried-over energy (prior() is not to be
    // read): what one render thread records into before its sums are added to o's (add()),
    // so that threads do not contend for the cells they share.
    static std::unique_ptr<GuideStats> sameLayout(const GuideStats& o);
    // The bytes these statistics take (layout, sums, counts, carried-over energy).
    size_t bytes() const;
    // The bytes a sameLayout copy of them takes (no carried-over energy).
    size_t sameLayoutBytes() const;

    // One record: radiance `value` (luminance over the density of d) arriving at p from d.
    // Thread-safe; the totals do not depend on the order of the calls.
    void record(const Point3f& p, const Vector3f& d, float value) {
        record(layout_.leafOf(p), p, d, value);
    }
    // The same for a caller that knows p's spatial leaf (layout().leafOf(p); the guide these
    // statistics were laid out from numbers its leaves alike).
    void record(uint32_t leaf, const Point3f& p, const Vector3f& d, float value);
    // What a guided vertex at p learns about its BSDF fraction: the square of its integrand
    // (f cos L, luminance) over the density it was drawn with, `f2OverPdf`, and the densities
    // of its direction under the BSDF and under the guide it sampled from. For each candidate
    // fraction a, f2OverPdf / (a bsdfPdf + (1 - a) guidePdf) estimates the second moment of
    // the vertex's estimator had it sampled with a; learn() keeps the smallest.
    void recordFraction(const Point3f& p, float f2OverPdf, float bsdfPdf, float guidePdf) {
        recordFraction(layout_.leafOf(p), p, f2OverPdf, bsdfPdf, guidePdf);
    }
    void recordFraction(uint32_t leaf, const Point3f& p, float f2OverPdf, float bsdfPdf,
                        float guidePdf);
    // Adds another iteration's statistics of the same layout (a unit's, on a farm).
    void add(const GuideStats& o);

    const SDLayout& layout() const { return layout_; }
    // A digest of the layout (cube, spatial tree, directional trees): statistics with equal
    // digests were laid out alike (guide_wire.h compares them).
    uint64_t layoutDigest() const { return digest_; }
    uint64_t records(uint32_t leaf) const { return count_[leaf].load(std::memory_order_relaxed); }
    uint64_t fractionRecords(uint32_t leaf) const {
        return fractionRecords_[leaf].load(std::memory_order_relaxed);
    }
    // The sum of the records of quadrant q of node n.
    double sum(uint32_t n, uint32_t q) const;
    // The same sum as the fixed-point integer it is (cell node * 4 + quadrant), and candidate
    // k's second-moment sum of leaf `leaf`.
    const FixedSum& cellSum(size_t cell) const { return cells_[cell]; }
    const FixedSum& moment(uint32_t leaf, int k) const {
        return moments_[size_t(leaf) * kFractions + size_t(k)];
    }
    // The bounds of the points record() and recordFraction() saw (finite ones): exact, and the
    // same in any order. Empty (lo above hi) before the first.
    bool hasBounds() const {
        return lo_[0].load(std::memory_order_relaxed) <= hi_[0].load(std::memory_order_relaxed);
    }
    Point3f boundsLo() const;
    Point3f boundsHi() const;
    // The energy quadrant q of node n carries over from the guide these statistics were laid
    // out from: every earlier iteration's records keep counting (each estimates its cell's
    // radiance whatever density drew it), so that light few paths find is not forgotten by
    // an iteration that missed it. Not part of the records: add() leaves it alone.
    double prior(uint32_t n, uint32_t q) const { return prior_[size_t(n) * 4 + q]; }

    // The learnt fraction of leaf `leaf`: 0 with too few records.
    float bestFraction(uint32_t leaf) const;
    // Over the leaves that learn a fraction: the sum of their second moments under the
    // fractions they learn, over the same under the BSDF alone (fraction 1). It estimates the
    // share of the guided vertices' second moment that is left when those leaves sample with
    // their learnt fractions (1: nothing gained). Negative when no leaf learns a fraction.
    double momentRatio() const;

private:
    friend void addStats(GuideStats&, std::string_view, const StatsExpectation&);
    explicit GuideStats(SDLayout layout, bool withPrior = true);
    // The candidate (index into kBsdfFractions) leaf `leaf` learns; -1 with too few records
    // or no second moment.
    int bestFractionIndex(uint32_t leaf) const;
    // Widens the bounds to hold p (points with a coordinate that is not finite are left out).
    void extend(const Point3f& p);
    void extend(const Point3f& lo, const Point3f& hi);
    SDLayout layout_;
    uint64_t digest_ = 0;
    std::unique_ptr<FixedSum[]> cells_;                         // per node * 4 + quadrant
    std::unique_ptr<std::atomic<uint64_t>[]> count_;            // per spatial leaf
    std::vector<double> prior_;                                 // per node * 4 + quadrant
    std::unique_ptr<FixedSum[]> moments_;                       // per leaf * kFractions + candidate
    std::unique_ptr<std::atomic<uint64_t>[]> fractionRecords_;  // per spatial leaf
    std::atomic<float> lo_[3], hi_[3];                          // the points' bounds
};

// The next iteration's guide from this iteration's statistics: the recorded energies, with
// spatial leaves of more than spatialThreshold * sqrt(spp) records split (their children
// start from copies of their directional tree) while the size bound allows. Statistics laid
// out without a cube (from Guide::first()) give the guide a cube around the bounds of their
// points, with a margin (edge 1 for a box of no extent); without any point, none yet.
Guide learn(const GuideStats& stats, double iterationSpp, const GuideParams& p);

}  // namespace tessera
