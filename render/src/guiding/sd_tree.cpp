#include "tessera/render/guiding/sd_tree.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

namespace tessera {

namespace {

constexpr double kFixedScale = 4294967296.0;       // 2^32: values are sums of multiples of 2^-32
constexpr double kTwo64 = 18446744073709551616.0;  // 2^64
constexpr double kMaxValue = 4503599627370496.0;   // 2^52: larger records are clamped

float coord(const Point3f& p, int axis) { return axis == 0 ? p.x : axis == 1 ? p.y : p.z; }

// Copies the directional tree under `node` of `quad`/`energy` to their ends; returns the copy's
// root.
uint32_t copyTree(std::vector<std::array<uint32_t, 4>>& quad,
                  std::vector<std::array<float, 4>>& energy, uint32_t node) {
    const uint32_t copy = uint32_t(quad.size());
    quad.push_back({0, 0, 0, 0});
    energy.push_back(energy[node]);
    for (uint32_t q = 0; q < 4; ++q)
        if (uint32_t c = quad[node][q]) {
            uint32_t cc = copyTree(quad, energy, c);
            quad[copy][q] = cc;
        }
    return copy;
}

void halveTree(const std::vector<std::array<uint32_t, 4>>& quad,
               std::vector<std::array<float, 4>>& energy, uint32_t node) {
    for (float& e : energy[node]) e *= 0.5f;
    for (uint32_t c : quad[node])
        if (c) halveTree(quad, energy, c);
}

size_t treeNodes(const std::vector<std::array<uint32_t, 4>>& quad, uint32_t node) {
    size_t n = 1;
    for (uint32_t c : quad[node])
        if (c) n += treeNodes(quad, c);
    return n;
}

// The cube around [lo, hi]: its longest edge (1 for a box of no extent), with a margin so that
// points on the bounds are inside.
void setCube(SDLayout& L, const Point3f& lo, const Point3f& hi) {
    Vector3f extent = hi - lo;
    float edge = std::max({extent.x, extent.y, extent.z});
    if (!(edge > 0) || !std::isfinite(edge)) edge = 1;
    L.size = edge * 1.002f;
    L.origin = lo - Vector3f(edge * 0.001f);
}

// Atomic minimum and maximum of floats: exact, so the result is the same in any order (-0 is
// stored as +0, which it equals, so that not even its bits depend on the order).
void atomicMin(std::atomic<float>& a, float v) {
    if (v == 0) v = 0;
    float cur = a.load(std::memory_order_relaxed);
    while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
    }
}
void atomicMax(std::atomic<float>& a, float v) {
    if (v == 0) v = 0;
    float cur = a.load(std::memory_order_relaxed);
    while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
    }
}

// A 64-bit digest of a layout's values, a word at a time (SplitMix64's finaliser mixes each).
struct Digest {
    uint64_t h = 0x6c61796f75742121ull;
    void add(uint64_t v) {
        v += 0x9e3779b97f4a7c15ull;
        v = (v ^ (v >> 30)) * 0xbf58476d1ce4e5b9ull;
        v = (v ^ (v >> 27)) * 0x94d049bb133111ebull;
        h = (h ^ v ^ (v >> 31)) * 0x100000001b3ull;
    }
    void add(float f) {
        uint32_t u;
        std::memcpy(&u, &f, sizeof u);
        add(uint64_t(u));
    }
};

uint64_t layoutDigestOf(const SDLayout& L) {
    Digest d;
    d.add(L.origin.x), d.add(L.origin.y), d.add(L.origin.z), d.add(L.size);
    d.add(uint64_t(L.space.size()));
    for (const SDLayout::SpaceNode& n : L.space)
        d.add(uint64_t(n.child[0]) | uint64_t(n.child[1]) << 32),
            d.add(uint64_t(n.leaf) << 8 | n.axis);
    d.add(uint64_t(L.leafRoot.size()));
    for (uint32_t r : L.leafRoot) d.add(uint64_t(r));
    d.add(uint64_t(L.quad.size()));
    for (const auto& q : L.quad)
        d.add(uint64_t(q[0]) | uint64_t(q[1]) << 32), d.add(uint64_t(q[2]) | uint64_t(q[3]) << 32);
    return d.h;
}

}  // namespace

float guideAtan2(float y, float x) {
    // Cephes' single-precision arctangent (a few ulp from libm's) without branches: the guide
    // maps every direction it samples, weighs or records, so this sits on the guided paths'
    // hot path, where libm's call and its branches cost. The ratio of the smaller to the
    // larger magnitude is in [0, 1], reduced to [-tan(pi/8), tan(pi/8)] once.
    const float ax = std::abs(x), ay = std::abs(y);
    const float hi = std::max(ax, ay), lo = std::min(ax, ay);
    const float t = hi > 0 ? lo / hi : 0.0f;
    const bool reduce = t > 0.41421356237309503f;
    const float a = reduce ? (t - 1) / (t + 1) : t;
    const float z = a * a;
    float r = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z -
               3.33329491539e-1f) *
                  z * a +
              a;
    r += reduce ? 0.78539816339744831f : 0.0f;
    r = ay > ax ? 1.57079632679489662f - r : r;
    r = std::signbit(x) ? 3.14159265358979324f - r : r;
    return std::signbit(y) ? -r : r;
}

Point2f directionToSquare(const Vector3f& d) {
    float cosTheta = std::clamp(d.z, -1.0f, 1.0f);
    float phi = guideAtan2(d.y, d.x);
    if (phi < 0) phi += 2 * kPi;
    float x = (cosTheta + 1) * 0.5f, y = phi * (0.5f * kInvPi);
    // Keep both in [0, 1): the cells are half-open.
    return {std::min(x, 0x1.fffffep-1f), std::min(std::max(y, 0.0f), 0x1.fffffep-1f)};
}

Vector3f squareToDirection(Point2f p) {
    float cosTheta = 2 * p.x - 1;
    float sinTheta = safeSqrt(1 - cosTheta * cosTheta);
    float phi = 2 * kPi * p.y;
    return {sinTheta * std::cos(phi), sinTheta * std::sin(phi), cosTheta};
}

uint32_t SDLayout::leafOf(const Point3f& p) const {
    float q[3] = {0, 0, 0};
    if (hasCube())
        for (int a = 0; a < 3; ++a) {
            float v = (coord(p, a) - coord(origin, a)) / size;
            q[a] = std::isfinite(v) ? std::clamp(v, 0.0f, 0x1.fffffep-1f) : 0.0f;
        }
    // The walk is a chain of dependent loads, and which half a point falls in is as good as
    // random from one node to the next: the coordinates stay in registers and the halves are
    // chosen without branches. 2v and 2v - 1 are exact in float for v in [0, 1) and stay
    // below 1.
    float x = q[0], y = q[1], z = q[2];
    uint32_t n = 0;
    for (;;) {
        const SpaceNode& s = space[n];
        if (s.child[0] == 0) return s.leaf;
        const uint32_t a = s.axis;
        const float v = a == 0 ? x : (a == 1 ? y : z);
        const uint32_t upper = v >= 0.5f;
        const float w = 2 * v - float(upper);
        x = a == 0 ? w : x;
        y = a == 1 ? w : y;
        z = a == 2 ? w : z;
        n = s.child[upper];
    }
}

void SDLayout::cellOf(uint32_t root, Point2f p, uint32_t& node, uint32_t& quadrant) const {
    node = root;
    for (;;) {
        uint32_t xb = p.x >= 0.5f, yb = p.y >= 0.5f;
        uint32_t q = xb + 2 * yb;
        uint32_t c = quad[node][q];
        if (c == 0) {
            quadrant = q;
            return;
        }
        p.x = std::min(2 * p.x - float(xb), 0x1.fffffep-1f);
        p.y = std::min(2 * p.y - float(yb), 0x1.fffffep-1f);
        node = c;
    }
}

size_t SDLayout::bytes() const {
    return space.size() * sizeof(SpaceNode) + leafRoot.size() * sizeof(uint32_t) +
           quad.size() * sizeof(quad[0]);
}

void Guide::setLearnt() {
    learnt_ = std::any_of(total_.begin(), total_.end(), [](float t) { return t > 0; });
}

Guide Guide::first() {
    Guide g;
    g.layout_.space.push_back({});
    g.layout_.leafRoot.push_back(0);
    g.layout_.quad.push_back({0, 0, 0, 0});
    g.energy_.push_back({0, 0, 0, 0});
    g.total_.push_back(0);
    g.fraction_.push_back(0);
    return g;
}

size_t Guide::bytes() const {
    return layout_.bytes() + energy_.size() * sizeof(energy_[0]) +
           (total_.size() + fraction_.size()) * sizeof(float);
}

Vector3f Guide::sample(uint32_t leaf, Point2f u, float& pdf) const {
    // Each level picks a column by its energy with u.x, then a cell in it with u.y, and
    // reuses what is left of both numbers for the next level.
    double ux = std::min(double(u.x), 0x1.fffffffffffffp-1);
    double uy = std::min(double(u.y), 0x1.fffffffffffffp-1);
    double ox = 0, oy = 0, size = 1;
    uint32_t node = layout_.leafRoot[leaf];
    for (;;) {
        const std::array<float, 4>& e = energy_[node];
        double total = double(e[0]) + e[1] + e[2] + e[3];
        if (!(total > 0)) break;  // uniform inside this cell
        double left = (double(e[0]) + e[2]) / total;
        uint32_t xb;
        if (ux < left) {
            xb = 0;
            ux /= left;
        } else {
            xb = 1;
            ux = (ux - left) / (1 - left);
        }
        double col = xb ? double(e[1]) + e[3] : double(e[0]) + e[2];
        double low = double(e[xb]) / col;
        uint32_t yb;
        if (uy < low) {
            yb = 0;
            uy /= low;
        } else {
            yb = 1;
            uy = (uy - low) / (1 - low);
        }
        ux = std::clamp(ux, 0.0, 0x1.fffffffffffffp-1);
        uy = std::clamp(uy, 0.0, 0x1.fffffffffffffp-1);
        uint32_t q = xb + 2 * yb;
        size *= 0.5;
        ox += xb * size;
        oy += yb * size;
        uint32_t c = layout_.quad[node][q];
        if (c == 0) break;
        node = c;
    }
    Point2f p(float(ox + ux * size), float(oy + uy * size));
    p.x = std::min(p.x, 0x1.fffffep-1f);
    p.y = std::min(p.y, 0x1.fffffep-1f);
    // The density as pdf() gives it for the direction, not the walk's: rounding in the
    // mapping can move a direction across the edge of a deep cell, and the mixture's density
    // must be one function of the direction for every strategy that weighs against it.
    Vector3f d = squareToDirection(p);
    pdf = this->pdf(leaf, d);
    return d;
}

float Guide::pdf(uint32_t leaf, const Vector3f& d) const {
    if (!(total_[leaf] > 0)) return 0;
    Point2f p = directionToSquare(d);
    double density = 1;
    uint32_t node = layout_.leafRoot[leaf];
    for (;;) {
        const std::array<float, 4>& e = energy_[node];
        double total = double(e[0]) + e[1] + e[2] + e[3];
        if (!(total > 0)) break;
        uint32_t xb = p.x >= 0.5f, yb = p.y >= 0.5f;
        uint32_t q = xb + 2 * yb;
        density *= 4 * double(e[q]) / total;
        if (density == 0) return 0;
        uint32_t c = layout_.quad[node][q];
        if (c == 0) break;
        p.x = std::min(2 * p.x - float(xb), 0x1.fffffep-1f);
        p.y = std::min(2 * p.y - float(yb), 0x1.fffffep-1f);
        node = c;
    }
    return float(density * kInvFourPi);
}

void FixedSum::add(double value) {
    if (!(value > 0)) return;
    double fixed = std::min(value, kMaxValue) * kFixedScale;
    uint64_t high = 0, low;
    if (fixed < kTwo64) {
        low = uint64_t(fixed);
    } else {
        high = uint64_t(fixed / kTwo64);
        low = uint64_t(fixed - double(high) * kTwo64);
    }
    // 128-bit addition: the thread whose addition wraps the low word carries.
    uint64_t before = lo.fetch_add(low, std::memory_order_relaxed);
    if (before + low < before) ++high;
    if (high) hi.fetch_add(high, std::memory_order_relaxed);
}

void FixedSum::add(const FixedSum& o) {
    uint64_t low = o.lo.load(std::memory_order_relaxed);
    uint64_t high = o.hi.load(std::memory_order_relaxed);
    uint64_t before = lo.fetch_add(low, std::memory_order_relaxed);
    if (before + low < before) ++high;
    hi.fetch_add(high, std::memory_order_relaxed);
}

double FixedSum::value() const {
    return (double(hi.load(std::memory_order_relaxed)) * kTwo64 +
            double(lo.load(std::memory_order_relaxed))) /
           kFixedScale;
}

GuideStats::GuideStats(SDLayout layout, bool withPrior)
    : layout_(std::move(layout)), digest_(layoutDigestOf(layout_)) {
    for (int a = 0; a < 3; ++a) lo_[a] = kInfinity, hi_[a] = -kInfinity;
    const size_t cells = layout_.quad.size() * 4, leaves = layout_.leafRoot.size();
    cells_ = std::make_unique<FixedSum[]>(cells);
    count_ = std::make_unique<std::atomic<uint64_t>[]>(leaves);
    if (withPrior) prior_.assign(cells, 0.0);
    moments_ = std::make_unique<FixedSum[]>(leaves * kFractions);
    fractionRecords_ = std::make_unique<std::atomic<uint64_t>[]>(leaves);
    for (size_t i = 0; i < leaves; ++i) count_[i] = 0, fractionRecords_[i] = 0;
}

std::unique_ptr<GuideStats> GuideStats::sameLayout(const GuideStats& o) {
    return std::unique_ptr<GuideStats>(new GuideStats(o.layout_, false));
}

size_t GuideStats::bytes() const { return sameLayoutBytes() + prior_.size() * sizeof(double); }

size_t GuideStats::sameLayoutBytes() const {
    const size_t cells = layout_.quad.size() * 4, leaves = layout_.leafRoot.size();
    return layout_.bytes() + cells * sizeof(FixedSum) +
           leaves * (2 * sizeof(std::atomic<uint64_t>) + kFractions * sizeof(FixedSum));
}

std::unique_ptr<GuideStats> GuideStats::next(const Guide& g, const GuideParams& p) {
    const SDLayout& from = g.layout_;
    SDLayout to;
    to.origin = from.origin;
    to.size = from.size;
    to.space = from.space;
    to.leafRoot.resize(from.leafRoot.size());
    // The guide learnt from these statistics has their layout: its nodes (layout and
    // energies) within the bound, shared evenly by the spatial leaves.
    const size_t leaves = from.leafRoot.size();
    const size_t spatialBytes = to.space.size() * sizeof(SDLayout::SpaceNode) +
                                leaves * (sizeof(uint32_t) + 2 * sizeof(float));
    const size_t nodeBytes = sizeof(to.quad[0]) + sizeof(g.energy_[0]);
    const size_t perLeaf = std::max<size_t>(
        1, (p.maxBytes > spatialBytes ? p.maxBytes - spatialBytes : 0) / nodeBytes / leaves);
    const uint32_t kNone = ~0u;
    struct Pending {
        uint32_t node, old;  // old: the guide's node at the same cell, kNone where the guide
                             // is coarser (its share then divides evenly)
        double share;
        int depth;
    };
    std::vector<Pending> queue;
    std::vector<std::pair<size_t, double>> prior;  // (cell, energy) carried over
    for (size_t l = 0; l < leaves; ++l) {
        const uint32_t root = uint32_t(to.quad.size());
        to.quad.push_back({0, 0, 0, 0});
        to.leafRoot[l] = root;
        // Breadth first, so that a leaf that reaches its share of the bound is refined evenly.
        // A leaf without energy starts evenly divided.
        const double total = g.total_[l];
        size_t nodes = 1;
        queue.assign(1, {root, total > 0 ? from.leafRoot[l] : kNone, 1.0, 1});
        for (size_t h = 0; h < queue.size(); ++h) {
            const Pending cur = queue[h];
            for (uint32_t q = 0; q < 4; ++q) {
                double share =
                    cur.old != kNone ? double(g.energy_[cur.old][q]) / total : cur.share / 4;
                if (!(share > p.directionalThreshold) || nodes >= perLeaf ||
                    cur.depth >= p.maxDirectionalDepth) {
                    if (total > 0) prior.emplace_back(size_t(cur.node) * 4 + q, share * total);
                    continue;
                }
                const uint32_t c = uint32_t(to.quad.size());
                to.quad.push_back({0, 0, 0, 0});
                to.quad[cur.node][q] = c;
                ++nodes;
                const uint32_t oc = cur.old != kNone ? from.quad[cur.old][q] : 0;
                queue.push_back({c, oc ? oc : kNone, share, cur.depth + 1});
            }
        }
    }
    auto stats = std::unique_ptr<GuideStats>(new GuideStats(std::move(to)));
    for (auto [cell, e] : prior) stats->prior_[cell] = e;
    return stats;
}

void GuideStats::extend(const Point3f& p) {
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))) return;
    extend(p, p);
}

void GuideStats::extend(const Point3f& lo, const Point3f& hi) {
    for (int a = 0; a < 3; ++a) {
        atomicMin(lo_[a], coord(lo, a));
        atomicMax(hi_[a], coord(hi, a));
    }
}

Point3f GuideStats::boundsLo() const {
    return {lo_[0].load(std::memory_order_relaxed), lo_[1].load(std::memory_order_relaxed),
            lo_[2].load(std::memory_order_relaxed)};
}

Point3f GuideStats::boundsHi() const {
    return {hi_[0].load(std::memory_order_relaxed), hi_[1].load(std::memory_order_relaxed),
            hi_[2].load(std::memory_order_relaxed)};
}

void GuideStats::record(uint32_t leaf, const Point3f& p, const Vector3f& d, float value) {
    extend(p);
    count_[leaf].fetch_add(1, std::memory_order_relaxed);
    if (!(value > 0)) return;
    uint32_t node, q;
    layout_.cellOf(layout_.leafRoot[leaf], directionToSquare(d), node, q);
    cells_[size_t(node) * 4 + q].add(double(value));
}

void GuideStats::recordFraction(uint32_t leaf, const Point3f& p, float f2OverPdf, float bsdfPdf,
                                float guidePdf) {
    if (!(f2OverPdf >= 0) || !(bsdfPdf >= 0) || !(guidePdf >= 0)) return;
    extend(p);
    fractionRecords_[leaf].fetch_add(1, std::memory_order_relaxed);
    for (int k = 0; k < kFractions; ++k) {
        double a = kBsdfFractions[k], mix = a * bsdfPdf + (1 - a) * guidePdf;
        // A direction the candidate could not draw: its estimator would miss it entirely.
        moments_[size_t(leaf) * kFractions + k].add(mix > 0 ? double(f2OverPdf) / mix
                                                            : (f2OverPdf > 0 ? kMaxValue : 0));
    }
}

int GuideStats::bestFractionIndex(uint32_t leaf) const {
    // Fewer records say little about a second moment (heavy tails).
    constexpr uint64_t kMinRecords = 256;
    if (fractionRecords_[leaf].load(std::memory_order_relaxed) < kMinRecords) return -1;
    int best = -1;
    double lowest = 0;
    for (int k = 0; k < kFractions; ++k) {
        double m = moment(leaf, k).value();
        if (best < 0 || m < lowest) best = k, lowest = m;
    }
    return lowest > 0 ? best : -1;
}

float GuideStats::bestFraction(uint32_t leaf) const {
    const int k = bestFractionIndex(leaf);
    return k < 0 ? 0.0f : kBsdfFractions[k];
}

double GuideStats::momentRatio() const {
    double guided = 0, bsdf = 0;
    for (uint32_t l = 0; l < uint32_t(layout_.leafRoot.size()); ++l) {
        const int k = bestFractionIndex(l);
        if (k < 0) continue;
        guided += moment(l, k).value();
        bsdf += moment(l, kFractions - 1).value();
    }
    return bsdf > 0 ? guided / bsdf : -1.0;
}

void GuideStats::add(const GuideStats& o) {
    const size_t cells = layout_.quad.size() * 4, leaves = layout_.leafRoot.size();
    for (size_t i = 0; i < cells; ++i) cells_[i].add(o.cells_[i]);
    for (size_t l = 0; l < leaves; ++l) {
        count_[l].fetch_add(o.count_[l].load(std::memory_order_relaxed), std::memory_order_relaxed);
        fractionRecords_[l].fetch_add(o.fractionRecords_[l].load(std::memory_order_relaxed),
                                      std::memory_order_relaxed);
    }
    for (size_t i = 0; i < leaves * kFractions; ++i) moments_[i].add(o.moments_[i]);
    if (o.hasBounds()) extend(o.boundsLo(), o.boundsHi());
}

double GuideStats::sum(uint32_t n, uint32_t q) const { return cells_[size_t(n) * 4 + q].value(); }

Guide learn(const GuideStats& stats, double iterationSpp, const GuideParams& p) {
    Guide g;
    g.layout_ = stats.layout();
    SDLayout& L = g.layout_;
    if (!L.hasCube() && stats.hasBounds()) setCube(L, stats.boundsLo(), stats.boundsHi());
    // Energies bottom-up: a node's children come after it.
    std::vector<std::array<double, 4>> e(L.quad.size());
    for (size_t n = L.quad.size(); n-- > 0;)
        for (uint32_t q = 0; q < 4; ++q) {
            uint32_t c = L.quad[n][q];
            e[n][q] = c ? e[c][0] + e[c][1] + e[c][2] + e[c][3]
                        : stats.sum(uint32_t(n), q) + stats.prior(uint32_t(n), q);
        }
    g.energy_.resize(L.quad.size());
    for (size_t n = 0; n < L.quad.size(); ++n)
        for (uint32_t q = 0; q < 4; ++q) g.energy_[n][q] = float(e[n][q]);
    g.total_.resize(L.leafRoot.size());
    g.fraction_.resize(L.leafRoot.size());
    for (size_t l = 0; l < L.leafRoot.size(); ++l) {
        const auto& r = g.energy_[L.leafRoot[l]];
        g.total_[l] = r[0] + r[1] + r[2] + r[3];
        g.fraction_[l] = stats.bestFraction(uint32_t(l));
    }

    // Spatial refinement: a leaf of n records splits in two of n/2 each, and so on.
    const double threshold = p.spatialThreshold * std::sqrt(std::max(iterationSpp, 1.0) / 4);
    std::vector<double> records(L.leafRoot.size());
    for (size_t l = 0; l < records.size(); ++l) records[l] = double(stats.records(uint32_t(l)));
    std::vector<uint32_t> nodeOfLeaf(L.leafRoot.size());
    for (uint32_t s = 0; s < L.space.size(); ++s)
        if (L.space[s].child[0] == 0) nodeOfLeaf[L.space[s].leaf] = s;
    for (uint32_t l = 0; l < records.size(); ++l) {
        while (records[l] > threshold) {
            size_t copy = treeNodes(L.quad, L.leafRoot[l]);
            size_t more = 2 * sizeof(SDLayout::SpaceNode) + sizeof(uint32_t) + 2 * sizeof(float) +
                          copy * (sizeof(L.quad[0]) + sizeof(g.energy_[0]));
            if (g.bytes() + more > p.maxBytes) break;
            uint32_t s = nodeOfLeaf[l];
            uint32_t right = uint32_t(L.leafRoot.size());
            // Each half of the region gets half of what it saw.
            halveTree(L.quad, g.energy_, L.leafRoot[l]);
            g.total_[l] *= 0.5f;
            uint32_t rootCopy = copyTree(L.quad, g.energy_, L.leafRoot[l]);
            L.leafRoot.push_back(rootCopy);
            g.total_.push_back(g.total_[l]);
            g.fraction_.push_back(g.fraction_[l]);
            uint8_t axis = uint8_t((L.space[s].axis + 1) % 3);
            uint32_t c0 = uint32_t(L.space.size());
            SDLayout::SpaceNode a, b;
            a.leaf = l, a.axis = axis;
            b.leaf = right, b.axis = axis;
            L.space.push_back(a);
            L.space.push_back(b);
            L.space[s].child[0] = c0;
            L.space[s].child[1] = c0 + 1;
            // The split node's axis is the one it splits along; the children split next.
            nodeOfLeaf[l] = c0;
            nodeOfLeaf.push_back(c0 + 1);
            records[l] /= 2;
            records.push_back(records[l]);
        }
    }
    g.setLearnt();
    return g;
}

}  // namespace tessera
