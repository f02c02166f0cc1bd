#include "tessera/error_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "tessera/error.h"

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
    acc_.reset(width, height);
    own_.assign(size_t(width) * height * kOwn, 0.0);
    passes_.assign(size_t(width) * height, 0u);
    groups_.assign(size_t(width) * height * 2, 0u);
    tiles_.clear();
    tileIndex_.clear();
    norm_.assign(size_t(width) * height * 5, 0.0);
}

void ErrorEstimator::addToGroup(size_t i, uint32_t half, const float* s, uint32_t count,
                                double* g) {
    double* o = &own_[i * kOwn + half * kHalf];
    const double w = s[3], gW = g ? g[3] : 0.0;
    for (int c = 0; c < 3; ++c) {
        const double gS = g ? g[c] : 0.0;
        const double before = gW > 0 ? gS * gS / gW : 0.0;
        const double after = (gS + s[c]) * (gS + s[c]) / (gW + w);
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
    // Every check before anything changes: a refused tile leaves the state as it was.
    if (!t.region.contains(t.tile)) throwError("tile rectangle lies outside its region");
    if (t.replicate != 0 && (t.replicate & (t.replicate - 1)) != 0)
        throwError("tile with a replicate size of {} (a power of two or 0)", t.replicate);
    if (auto known = tileIndex_.find({t.tile.x0, t.tile.y0}); known != tileIndex_.end()) {
        const TileSums& ts = tiles_[known->second];
        if (!(ts.tile == t.tile) || !(ts.region == t.region))
            throwError("tile at ({}, {}) added with two different rectangles", t.tile.x0,
                       t.tile.y0);
    }
    acc_.add(t);  // validates the tile against the image
    auto [it, fresh] = tileIndex_.try_emplace({t.tile.x0, t.tile.y0}, tiles_.size());
    if (fresh) {
        TileSums ts;
        ts.tile = t.tile;
        ts.region = t.region;
        ts.rgbw.assign(t.rgbw.size(), 0.0);
        tiles_.push_back(std::move(ts));
    }
    TileSums& ts = tiles_[it->second];
    // The normalised sums change only where this tile reaches: replace its old share
    // (sums / old spp) by the new one, O(region) per add instead of O(image).
    double oldInv = ts.spp > 0 ? 1.0 / double(ts.spp) : 1.0;
    ts.spp += t.sampleEnd - t.sampleBegin;
    double newInv = ts.spp > 0 ? 1.0 / double(ts.spp) : 1.0;
    for (int y = ts.region.y0; y < ts.region.y1; ++y)
        for (int x = ts.region.x0; x < ts.region.x1; ++x) {
            size_t k = t.index(x, y) * 4;
            double* n = &norm_[idx(x, y) * 5];
            double* s = &ts.rgbw[k];
            for (int c = 0; c < 3; ++c) {
                n[c] -= s[c] * oldInv;
                s[c] += t.rgbw[k + c];
                n[c] += s[c] * newInv;
            }
            n[3] -= s[3] * oldInv;
            n[4] -= s[3] * oldInv * oldInv;
            s[3] += t.rgbw[k + 3];
            n[3] += s[3] * newInv;
            n[4] += s[3] * newInv * newInv;
        }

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
    for (int y = t.tile.y0; y < t.tile.y1; ++y)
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
    // A complete block takes no more passes: its sums are no longer needed.
    if (group && r > 0 && group->samples >= r) ts.open.erase(block);
}

std::optional<Rect> ErrorEstimator::regionOf(const Rect& tile) const {
    auto it = tileIndex_.find({tile.x0, tile.y0});
    if (it == tileIndex_.end()) return std::nullopt;
    return tiles_[it->second].region;
}

uint32_t ErrorEstimator::minPasses(const Rect& r) const {
    Rect c = r.intersect(Rect{0, 0, width(), height()});
    uint32_t m = std::numeric_limits<uint32_t>::max();
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) m = std::min(m, passes_[idx(x, y)]);
    return c.empty() ? 0 : m;
}

uint32_t ErrorEstimator::groups(int x, int y) const {
    return groups_[idx(x, y) * 2] + groups_[idx(x, y) * 2 + 1];
}

double ErrorEstimator::variance(int x, int y, int c) const {
    uint32_t p = groups(x, y);
    if (p < 2) return std::numeric_limits<double>::quiet_NaN();
    const double* a = &own_[idx(x, y) * kOwn];
    const double* b = a + kHalf;
    double s = a[c] + b[c], w = a[3] + b[3];
    double q = a[4 + c] + b[4 + c] - s * s / w;
    const double* n = &norm_[idx(x, y) * 5];
    // Cancellation can leave a tiny negative Q for a constant pixel.
    return std::max(q, 0.0) / double(p - 1) * n[4] / (n[3] * n[3]);
}

bool ErrorEstimator::pixelHalves(int x, int y, double& fromA, double& fromB) const {
    const size_t i = idx(x, y);
    const uint32_t pa = groups_[i * 2], pb = groups_[i * 2 + 1];
    if (pa < 2 || pb < 2) return false;
    const double* h[2] = {&own_[i * kOwn], &own_[i * kOwn + kHalf]};
    const double pn[2] = {double(pa), double(pb)};
    const double* n = &norm_[i * 5];
    const double merged = n[4] / (n[3] * n[3]);  // variance of the merged pixel per unit c
    double e[2] = {0, 0};
    for (int c = 0; c < 3; ++c) {
        double cUnit[2], mean[2];
        for (int k = 0; k < 2; ++k) {
            const double s = h[k][c], w = h[k][3];
            cUnit[k] = std::max(h[k][4 + c] - s * s / w, 0.0) / (pn[k] - 1);
            mean[k] = s / w;
        }
        for (int k = 0; k < 2; ++k) {
            const int o = 1 - k;
            e[k] += cUnit[k] * merged / denominator(mean[o], cUnit[o] / h[o][3]);
        }
    }
    fromA = e[0] / 3;
    fromB = e[1] / 3;
    return true;
}

Image ErrorEstimator::resolve() const {
    Image img(width(), height());
    for (size_t i = 0; i < size_t(width()) * height(); ++i) {
        const double* n = &norm_[i * 5];
        for (int c = 0; c < 3; ++c) img.rgb[i * 3 + c] = n[3] != 0 ? float(n[c] / n[3]) : 0.0f;
    }
    return img;
}

double ErrorEstimator::pixelRelMSE(int x, int y) const {
    double a, b;
    if (crossFitted(x, y) && pixelHalves(x, y, a, b)) return 0.5 * (a + b);
    // Fewer than two groups or too few samples per half: the pixel's own mean (biased low
    // on heavy tails).
    return pixelOwnRelMSE(x, y);
}

double ErrorEstimator::pixelOwnRelMSE(int x, int y) const {
    if (groups(x, y) < 2) return std::numeric_limits<double>::quiet_NaN();
    const double* n = &norm_[idx(x, y) * 5];
    double e = 0;
    for (int c = 0; c < 3; ++c) {
        double v = variance(x, y, c);
        double m = n[c] / n[3];
        e += v / denominator(m, v);
    }
    return e / 3;
}

double ErrorEstimator::ownRelMSE(const Rect& r) const {
    Rect c = r.intersect(Rect{0, 0, width(), height()});
    double s = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) s += pixelOwnRelMSE(x, y);
    return c.empty() ? std::numeric_limits<double>::quiet_NaN() : s / double(c.area());
}

double ErrorEstimator::tileRelMSE(const Rect& r) const {
    Rect c = r.intersect(Rect{0, 0, width(), height()});
    if (c.empty()) return std::numeric_limits<double>::quiet_NaN();
    double s = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
            double e = pixelRelMSE(x, y);
            if (std::isnan(e)) return e;
            s += e;
        }
    return s / double(c.area());
}

std::pair<double, double> ErrorEstimator::halfRelMSE(const Rect& r) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    Rect c = r.intersect(Rect{0, 0, width(), height()});
    if (c.empty()) return {nan, nan};
    double sa = 0, sb = 0;
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x) {
            double a, b;
            if (!pixelHalves(x, y, a, b)) return {nan, nan};
            sa += a;
            sb += b;
        }
    return {sa / double(c.area()), sb / double(c.area())};
}

bool ErrorEstimator::crossFitted(int x, int y) const {
    const double* own = &own_[idx(x, y) * kOwn];
    return std::min(own[7], own[kHalf + 7]) >= kCrossFitSamples;
}

bool ErrorEstimator::crossFitted(const Rect& r) const {
    Rect c = r.intersect(Rect{0, 0, width(), height()});
    for (int y = c.y0; y < c.y1; ++y)
        for (int x = c.x0; x < c.x1; ++x)
            if (!crossFitted(x, y)) return false;
    return true;
}

bool ErrorEstimator::reliable(const Rect& r) const {
    return reliability(r) == Reliability::Reliable;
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

ErrorEstimator::Reliability ErrorEstimator::reliability(const Rect& r) const {
    auto [a, b] = halfRelMSE(r);
    const bool fitted = crossFitted(r);
    return reliabilityOf(a, b, ownRelMSE(r), fitted);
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

namespace {

// Native-endian, fixed-width: checkpoints are read back by the same build on the same host.
class Writer {
public:
    template <class T>
    void pod(const T& v) {
        out.append(reinterpret_cast<const char*>(&v), sizeof(T));
    }
    template <class T>
    void vec(const std::vector<T>& v) {
        pod(uint64_t(v.size()));
        out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
    }
    std::string out;
};

class Reader {
public:
    explicit Reader(const std::string& s) : s_(s) {}
    template <class T>
    T pod() {
        T v;
        need(sizeof(T));
        std::memcpy(&v, s_.data() + off_, sizeof(T));
        off_ += sizeof(T);
        return v;
    }
    template <class T>
    void vec(std::vector<T>& v, size_t expected) {
        auto n = pod<uint64_t>();
        if (n != expected)
            throwError("estimator state: an array of {} where {} are due", n, expected);
        need(n * sizeof(T));
        v.resize(n);
        std::memcpy(v.data(), s_.data() + off_, n * sizeof(T));
        off_ += n * sizeof(T);
    }
    bool atEnd() const { return off_ == s_.size(); }

private:
    void need(size_t n) const {
        if (s_.size() - off_ < n) throwError("estimator state is truncated");
    }
    const std::string& s_;
    size_t off_ = 0;
};

constexpr uint32_t kMagic = 0x45455354;  // "TSEE"
constexpr uint32_t kVersion = 2;

void putRect(Writer& w, const Rect& r) {
    w.pod(int32_t(r.x0)), w.pod(int32_t(r.y0)), w.pod(int32_t(r.x1)), w.pod(int32_t(r.y1));
}
Rect getRect(Reader& r) {
    Rect x;
    x.x0 = r.pod<int32_t>(), x.y0 = r.pod<int32_t>(), x.x1 = r.pod<int32_t>(),
    x.y1 = r.pod<int32_t>();
    return x;
}

}  // namespace

std::string ErrorEstimator::save() const {
    Writer w;
    w.pod(kMagic), w.pod(kVersion);
    w.pod(int32_t(width())), w.pod(int32_t(height()));
    w.pod(uint64_t(acc_.invalidSamples()));
    w.vec(acc_.sums()), w.vec(acc_.counts());
    w.vec(own_), w.vec(passes_), w.vec(groups_), w.vec(norm_);
    w.pod(uint64_t(tiles_.size()));
    for (const TileSums& t : tiles_) {
        putRect(w, t.tile), putRect(w, t.region);
        w.pod(t.spp);
        w.vec(t.rgbw);
        w.pod(t.standalone);
        w.pod(uint64_t(t.open.size()));
        for (const auto& [block, g] : t.open) {
            w.pod(block), w.pod(g.samples), w.pod(g.half);
            w.vec(g.sums);
        }
    }
    return std::move(w.out);
}

void ErrorEstimator::load(const std::string& bytes) {
    Reader r(bytes);
    if (r.pod<uint32_t>() != kMagic) throwError("not an estimator state");
    if (uint32_t v = r.pod<uint32_t>(); v != kVersion)
        throwError("estimator state of version {}, this build reads {}", v, kVersion);
    int w = r.pod<int32_t>(), h = r.pod<int32_t>();
    if (w <= 0 || h <= 0 || w > 65536 || h > 65536) throwError("estimator state of a bad size");
    reset(w, h);
    const size_t px = size_t(w) * size_t(h);
    const auto invalid = r.pod<uint64_t>();
    std::vector<double> sums;
    std::vector<uint32_t> counts;
    r.vec(sums, px * 4);
    r.vec(counts, px);
    acc_.restore(std::move(sums), std::move(counts), invalid);
    r.vec(own_, px * kOwn);
    r.vec(passes_, px);
    r.vec(groups_, px * 2);
    r.vec(norm_, px * 5);
    auto n = r.pod<uint64_t>();
    if (n > px) throwError("estimator state with {} tiles for {} pixels", n, px);
    const Rect image{0, 0, w, h};
    for (uint64_t i = 0; i < n; ++i) {
        TileSums t;
        t.tile = getRect(r);
        t.region = getRect(r);
        if (t.tile.empty() || !image.contains(t.region) || !t.region.contains(t.tile))
            throwError("estimator state with a bad tile rectangle");
        t.spp = r.pod<uint64_t>();
        r.vec(t.rgbw, size_t(t.region.area()) * 4);
        t.standalone = r.pod<uint64_t>();
        auto groups = r.pod<uint64_t>();
        if (groups > (uint64_t(1) << 20)) throwError("estimator state with {} open groups", groups);
        for (uint64_t k = 0; k < groups; ++k) {
            auto block = r.pod<uint64_t>();
            OpenGroup g;
            g.samples = r.pod<uint64_t>();
            g.half = r.pod<uint32_t>();
            if (g.half > 1) throwError("estimator state with a bad group");
            r.vec(g.sums, size_t(t.tile.area()) * 4);
            if (!t.open.emplace(block, std::move(g)).second)
                throwError("estimator state with a group twice");
        }
        if (!tileIndex_.try_emplace({t.tile.x0, t.tile.y0}, tiles_.size()).second)
            throwError("estimator state with a tile twice");
        tiles_.push_back(std::move(t));
    }
    if (!r.atEnd()) throwError("estimator state has trailing bytes");
}

}  // namespace tessera
