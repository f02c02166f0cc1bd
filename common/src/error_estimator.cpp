#include "tessera/error_estimator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tessera/error.h"
#include "tessera/prefetch.h"

namespace tessera {

namespace {
constexpr int kHalf = 8;         // doubles per pixel and half in own_ (the 8th: samples)
constexpr int kOwn = 2 * kHalf;  // doubles per pixel in own_
// Two halves' estimates of a region that differ by more than this fraction of their sum
// say that the estimate rests on a few samples (docs/convergence.md).
constexpr double kAgreement = 0.2;
// Samples per pixel each half needs before its mean is the other half's denominator: with
// fewer, that mean is so noisy that 1/(m² + 0.01) is biased high (Jensen): 1.6x too high at
// 2 samples per half on the diffuse Cornell box. Validated from 32 on (docs/convergence.md).
constexpr double kCrossFitSamples = 32;
// The own-mean and the cross-fitted estimates must agree within these factors for the
// estimate to be trusted (reliabilityOf): below kCrossFitSamples, where the own-mean one is
// shown, and from there on. Measured on the project's and the validation scenes, the ratio
// separates ordinary light from heavy tails by far (docs/convergence.md).
constexpr double kBracket = 2.0;
constexpr double kBracketFitted = 3.0;

// The relMSE denominator μ² + 0.01 from a mean m of variance v: E[m²] = μ² + v, so m² − v,
// the correction limited to halving the denominator (v itself is noisy; unlimited, it made
// the estimate 40x too large at 8 spp).
double denominator(double m, double v) { return std::max(m * m - v + 0.01, 0.5 * (m * m + 0.01)); }
}  // namespace

void ErrorEstimator::reset(int width, int height) {
    width_ = width;
    height_ = height;
    own_.assign(size_t(width) * height * kOwn, 0.0);
    passes_.assign(size_t(width) * height, 0u);
    groups_.assign(size_t(width) * height * 2, 0u);
    tiles_.clear();
}

void ErrorEstimator::check(const WeightedTile& t) {
    if (t.replicate != 0 && (t.replicate & (t.replicate - 1)) != 0)
        throwError("tile with a replicate size of {} (a power of two or 0)", t.replicate);
}

const ErrorEstimator::TileGroups& ErrorEstimator::groupsOf(const Rect& tile) const {
    static const TileGroups none;
    auto it = tiles_.find({tile.x0, tile.y0});
    return it == tiles_.end() ? none : it->second;
}

void ErrorEstimator::addToGroup(size_t i, uint32_t half, const float* s, uint32_t count,
                                double* g) {
    double* o = &own_[i * kOwn + half * kHalf];
    const double w = s[3], gW = g ? g[3] : 0.0;
    // Reciprocals once per pixel rather than a division per channel.
    const double invBefore = gW > 0 ? 1.0 / gW : 0.0, invAfter = 1.0 / (gW + w);
    for (int c = 0; c < 3; ++c) {
        const double gS = g ? g[c] : 0.0;
        const double before = gS * gS * invBefore;
        const double after = (gS + s[c]) * (gS + s[c]) * invAfter;
        o[4 + c] += after - before;
        o[c] += s[c];
        if (g) g[c] += s[c];
    }
    o[3] += w;
    o[7] += count;
    if (!(gW > 0)) ++groups_[i * 2 + half];
    if (g) g[3] += w;
}

void ErrorEstimator::add(const WeightedTile& t) {
    check(t);
    TileGroups& ts = tiles_[{t.tile.x0, t.tile.y0}];
    ts.tile = t.tile;
    // The pass's group, and the half it belongs to. Groups alternate between the halves in
    // the order of their samples, so that the assignment does not depend on arrival order.
    const uint64_t b = t.sampleBegin, e = t.sampleEnd, r = t.replicate;
    OpenGroup* group = nullptr;
    uint64_t block = 0;
    uint32_t half = 0;
    if (e > b && r != 1 && (r == 0 || b / r == (e - 1) / r)) {
        block = r == 0 ? 0 : b / r;
        auto [g, first] = ts.open.try_emplace(block);
        group = &g->second;
        if (first) {
            group->half = uint32_t(block & 1);
            group->sums.assign(size_t(ts.tile.area()) * 4, 0.0);
        }
        group->samples += e - b;
        half = group->half;
    } else if (e > b) {
        half = uint32_t((b / (e - b)) & 1);
    } else {
        half = uint32_t(ts.standalone++ & 1);  // no sample range (synthetic tiles)
    }
    const size_t rowPixels = size_t(t.tile.width());
    for (int y = t.tile.y0; y < t.tile.y1; ++y) {
        if (y + 1 < t.tile.y1) {
            prefetchSpan(&own_[idx(t.tile.x0, y + 1) * kOwn], rowPixels * kOwn * sizeof(double));
            prefetchSpan(&groups_[idx(t.tile.x0, y + 1) * 2], rowPixels * 2 * sizeof(uint32_t));
            prefetchSpan(&passes_[idx(t.tile.x0, y + 1)], rowPixels * sizeof(uint32_t));
        }
        for (int x = t.tile.x0; x < t.tile.x1; ++x) {
            const float* s = &t.rgbw[t.index(x, y) * 4];
            // A pass that put no weight here says nothing about the pixel's mean.
            if (!(s[3] > 0)) continue;
            double* g = group ? &group->sums[(size_t(y - t.tile.y0) * size_t(t.tile.width()) +
                                              size_t(x - t.tile.x0)) *
                                             4]
                              : nullptr;
            addToGroup(idx(x, y), half, s, t.count[t.index(x, y)], g);
            ++passes_[idx(x, y)];
        }
    }
    // A complete block takes no more passes: its sums are no longer needed.
    if (group && r > 0 && group->samples >= r) ts.open.erase(block);
}

uint32_t ErrorEstimator::minPasses(const Rect& r) const {
    Rect c = r.intersect(image());
    uint32_t m = std::numeric_limits<uint32_t>::max();
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) m = std::min(m, passes_[idx(x, y)]);
    return c.empty() ? 0 : m;
}

uint32_t ErrorEstimator::groups(int x, int y) const {
    return groups_[idx(x, y) * 2] + groups_[idx(x, y) * 2 + 1];
}

void ErrorEstimator::variances(size_t i, const double* n, double v[3]) const {
    const double* a = &own_[i * kOwn];
    const double* b = a + kHalf;
    const uint32_t p = groups_[i * 2] + groups_[i * 2 + 1];
    // Reciprocals once per pixel rather than a division per channel: every query of the
    // estimate walks all pixels of a region.
    const double invW = 1.0 / (a[3] + b[3]);
    const double perGroup = n[4] / (n[3] * n[3]) / double(p - 1);
    for (int c = 0; c < 3; ++c) {
        const double s = a[c] + b[c];
        // Cancellation can leave a tiny negative Q for a constant pixel.
        const double q = a[4 + c] + b[4 + c] - s * s * invW;
        v[c] = std::max(q, 0.0) * perGroup;
    }
}

double ErrorEstimator::variance(const MergeBuffer& m, int x, int y, int c) const {
    if (groups(x, y) < 2) return std::numeric_limits<double>::quiet_NaN();
    double v[3];
    variances(idx(x, y), m.normalised(x, y), v);
    return v[c];
}

ErrorEstimator::PixelEstimate ErrorEstimator::pixelEstimate(const MergeBuffer& m, int x,
                                                            int y) const {
    PixelEstimate r;
    const size_t i = idx(x, y);
    const uint32_t pa = groups_[i * 2], pb = groups_[i * 2 + 1];
    if (pa + pb < 2) return r;
    const double* h[2] = {&own_[i * kOwn], &own_[i * kOwn + kHalf]};
    const double* n = m.normalised(x, y);
    // Every query of the estimate walks all pixels of a region: reciprocals once per pixel
    // keep its divisions to one per denominator.
    const double merged = n[4] / (n[3] * n[3]);  // variance of the merged pixel per unit c
    const double invN = 1.0 / n[3];
    double v[3];
    variances(i, n, v);
    r.own = 0;
    for (int c = 0; c < 3; ++c) r.own += v[c] / denominator(n[c] * invN, v[c]);
    r.own /= 3;
    if (pa < 2 || pb < 2) return r;
    const double invW[2] = {1.0 / h[0][3], 1.0 / h[1][3]};
    const double invP[2] = {1.0 / double(pa - 1), 1.0 / double(pb - 1)};
    double e[2] = {0, 0};
    for (int c = 0; c < 3; ++c) {
        double cUnit[2], mean[2];
        for (int k = 0; k < 2; ++k) {
            const double s = h[k][c];
            cUnit[k] = std::max(h[k][4 + c] - s * s * invW[k], 0.0) * invP[k];
            mean[k] = s * invW[k];
        }
        for (int k = 0; k < 2; ++k) {
            const int o = 1 - k;
            e[k] += cUnit[k] * merged / denominator(mean[o], cUnit[o] * invW[o]);
        }
    }
    r.halves = true;
    r.fromA = e[0] / 3;
    r.fromB = e[1] / 3;
    return r;
}

bool ErrorEstimator::pixelHalves(const MergeBuffer& m, int x, int y, double& fromA,
                                 double& fromB) const {
    const PixelEstimate p = pixelEstimate(m, x, y);
    if (!p.halves) return false;
    fromA = p.fromA;
    fromB = p.fromB;
    return true;
}

double ErrorEstimator::pixelRelMSE(const MergeBuffer& m, int x, int y) const {
    double a, b;
    if (crossFitted(x, y) && pixelHalves(m, x, y, a, b)) return 0.5 * (a + b);
    if (neighbourFitted(x, y)) return pixelNeighbourRelMSE(m, x, y);
    // Fewer than two groups or too few samples per half: the pixel's own mean (biased low
    // on heavy tails).
    return pixelOwnRelMSE(m, x, y);
}

bool ErrorEstimator::neighbourFitted(int x, int y) const {
    const size_t i = idx(x, y);
    const uint32_t pa = groups_[i * 2], pb = groups_[i * 2 + 1];
    return pa >= 1 && pb >= 1 && std::min(pa, pb) < 2 && crossFitted(x, y);
}

double ErrorEstimator::pixelNeighbourRelMSE(const MergeBuffer& m, int x, int y) const {
    double mean[3] = {0, 0, 0}, var[3] = {0, 0, 0};
    int n = 0, nv = 0;
    for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
            const int u = x + dx, v = y + dy;
            if ((dx == 0 && dy == 0) || u < 0 || v < 0 || u >= width_ || v >= height_) continue;
            const double* q = m.normalised(u, v);
            if (!(q[3] > 0)) continue;
            ++n;
            for (int c = 0; c < 3; ++c) mean[c] += q[c] / q[3];
            if (groups(u, v) < 2) continue;
            ++nv;
            double vn[3];
            variances(idx(u, v), q, vn);
            for (int c = 0; c < 3; ++c) var[c] += vn[c];
        }
    if (n == 0) return pixelOwnRelMSE(m, x, y);
    double vpx[3];
    variances(idx(x, y), m.normalised(x, y), vpx);
    double e = 0;
    for (int c = 0; c < 3; ++c) {
        // The variance of a mean of n neighbours: their mean variance over n.
        const double nbVar = nv > 0 ? var[c] / nv / n : 0.0;
        e += vpx[c] / denominator(mean[c] / n, nbVar);
    }
    return e / 3;
}

double ErrorEstimator::pixelOwnRelMSE(const MergeBuffer& m, int x, int y) const {
    return pixelEstimate(m, x, y).own;
}

double ErrorEstimator::ownRelMSE(const MergeBuffer& m, const Rect& r) const {
    Rect c = r.intersect(image());
    double s = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) s += pixelOwnRelMSE(m, x, y);
    return c.empty() ? std::numeric_limits<double>::quiet_NaN() : s / double(c.area());
}

double ErrorEstimator::tileRelMSE(const MergeBuffer& m, const Rect& r) const {
    Rect c = r.intersect(image());
    if (c.empty()) return std::numeric_limits<double>::quiet_NaN();
    double s = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
            double e = pixelRelMSE(m, x, y);
            if (std::isnan(e)) return e;
            s += e;
        }
    return s / double(c.area());
}

std::pair<double, double> ErrorEstimator::halfRelMSE(const MergeBuffer& m, const Rect& r) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    Rect c = r.intersect(image());
    if (c.empty()) return {nan, nan};
    double sa = 0, sb = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
            double a, b;
            if (!pixelHalves(m, x, y, a, b)) return {nan, nan};
            sa += a;
            sb += b;
        }
    return {sa / double(c.area()), sb / double(c.area())};
}

ErrorEstimator::RegionEstimate ErrorEstimator::regionEstimate(const MergeBuffer& m,
                                                              const Rect& r) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    RegionEstimate e;
    Rect c = r.intersect(image());
    if (c.empty()) {
        e.relMSE = e.own = nan;
        e.halves = {nan, nan};
        e.crossFitted = true;
        return e;
    }
    // Sums in the order the single queries take them: the same values to the last bit.
    double shown = 0, sa = 0, sb = 0, own = 0, ca = 0, cb = 0;
    int na = 0, nb = 0;
    bool halves = true, fitted = true, everywhere = true;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
            const PixelEstimate px = pixelEstimate(m, x, y);
            const double a = px.fromA, b = px.fromB, o = px.own;
            const bool h = px.halves;
            const bool f = crossFitted(x, y);
            const bool nf = !(f && h) && neighbourFitted(x, y);
            const double p = f && h ? 0.5 * (a + b) : nf ? pixelNeighbourRelMSE(m, x, y) : o;
            shown += p;
            ((x + y) % 2 ? cb : ca) += p;
            ++((x + y) % 2 ? nb : na);
            halves = halves && h;
            everywhere = everywhere && ((f && h) || nf);
            sa += a;
            sb += b;
            own += o;
            fitted = fitted && f;
        }
    const double area = double(c.area());
    e.relMSE = shown / area;
    e.halves = halves ? std::make_pair(sa / area, sb / area) : std::make_pair(nan, nan);
    e.own = own / area;
    e.crossFitted = fitted;
    e.checker = {na ? ca / na : nan, nb ? cb / nb : nan};
    e.everywhere = everywhere;
    return e;
}

bool ErrorEstimator::crossFitted(int x, int y) const {
    const double* own = &own_[idx(x, y) * kOwn];
    return std::min(own[7], own[kHalf + 7]) >= kCrossFitSamples;
}

bool ErrorEstimator::crossFitted(const Rect& r) const {
    Rect c = r.intersect(image());
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x)
            if (!crossFitted(x, y)) return false;
    return true;
}

ErrorEstimator::Reliability ErrorEstimator::neighbourReliabilityOf(double a, double b, double own,
                                                                   double shown) {
    if (std::isnan(a) || std::isnan(b) || std::isnan(own) || std::isnan(shown))
        return Reliability::TooFewGroups;
    if (std::abs(a - b) > kAgreement * (a + b)) return Reliability::HalvesDisagree;
    const double apart = std::max(own, shown), close = std::min(own, shown);
    return apart > kBracket * close ? Reliability::HalvesDisagree : Reliability::Reliable;
}

ErrorEstimator::RegionEstimate ErrorEstimator::RegionEstimate::mean(
    const std::vector<RegionEstimate>& parts, const std::vector<double>& areas) {
    RegionEstimate e;
    e.halves = {0, 0};
    e.checker = {0, 0};
    e.crossFitted = e.everywhere = true;
    double total = 0;
    for (size_t t = 0; t < parts.size(); ++t) {
        const RegionEstimate& p = parts[t];
        const double a = areas[t];
        total += a;
        e.relMSE += p.relMSE * a;
        e.halves.first += p.halves.first * a;
        e.halves.second += p.halves.second * a;
        e.own += p.own * a;
        e.checker.first += p.checker.first * a;
        e.checker.second += p.checker.second * a;
        e.crossFitted = e.crossFitted && p.crossFitted;
        e.everywhere = e.everywhere && p.everywhere;
    }
    for (double* v : {&e.relMSE, &e.halves.first, &e.halves.second, &e.own, &e.checker.first,
                      &e.checker.second})
        *v /= total;
    return e;
}

ErrorEstimator::Reliability ErrorEstimator::reliabilityOf(double a, double b, double own,
                                                          bool crossFitted) {
    if (std::isnan(a) || std::isnan(b)) return Reliability::TooFewGroups;
    if (std::abs(a - b) > kAgreement * (a + b)) return Reliability::HalvesDisagree;
    // The pixels' own means, which heavy tails bias low, against the cross-fitted halves,
    // which lean high where a half's mean missed what the other caught: the truth usually
    // lies between the two, and far apart they say that a few rare samples carry the image.
    const double c = 0.5 * (a + b);
    if (std::isnan(own)) return Reliability::TooFewGroups;
    const double apart = std::max(own, c), close = std::min(own, c);
    // Below 32 samples per half the shown estimate is the own-mean one: it must be within
    // kBracket of the truth's other side.
    if (!crossFitted)
        return apart > kBracket * close ? Reliability::TooFewGroups : Reliability::Reliable;
    return apart > kBracketFitted * close ? Reliability::HalvesDisagree : Reliability::Reliable;
}

ErrorEstimator::Reliability ErrorEstimator::reliability(const MergeBuffer& m, const Rect& r) const {
    return regionEstimate(m, r).reliability();
}

const char* reliabilityNote(ErrorEstimator::Reliability r) {
    switch (r) {
        case ErrorEstimator::Reliability::Reliable: return "";
        case ErrorEstimator::Reliability::TooFewGroups:
            return "too few independent passes or samples yet";
        case ErrorEstimator::Reliability::HalvesDisagree:
            return "a few rare samples carry it (its two halves, or its own spread and the other "
                   "half's, disagree)";
    }
    return "";
}

}  // namespace tessera
