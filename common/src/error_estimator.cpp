#include "tessera/error_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "tessera/error.h"

namespace tessera {

namespace {
constexpr int kOwn = 7;  // doubles per pixel in own_
}

void ErrorEstimator::reset(int width, int height) {
    acc_.reset(width, height);
    own_.assign(size_t(width) * height * kOwn, 0.0);
    passes_.assign(size_t(width) * height, 0u);
    tiles_.clear();
    tileIndex_.clear();
    norm_.assign(size_t(width) * height * 5, 0.0);
}

void ErrorEstimator::add(const WeightedTile& t) {
    // Every check before anything changes: a refused tile leaves the state as it was.
    if (!t.region.contains(t.tile)) throwError("tile rectangle lies outside its region");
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
    for (int y = t.tile.y0; y < t.tile.y1; ++y)
        for (int x = t.tile.x0; x < t.tile.x1; ++x) {
            const float* s = &t.rgbw[t.index(x, y) * 4];
            double w = s[3];
            // A pass that put no weight here says nothing about the pixel's mean.
            if (!(w > 0)) continue;
            double* o = &own_[idx(x, y) * kOwn];
            for (int c = 0; c < 3; ++c) {
                o[c] += s[c];
                o[4 + c] += double(s[c]) * double(s[c]) / w;
            }
            o[3] += w;
            ++passes_[idx(x, y)];
        }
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

double ErrorEstimator::variance(int x, int y, int c) const {
    uint32_t p = passes_[idx(x, y)];
    if (p < 2) return std::numeric_limits<double>::quiet_NaN();
    const double* o = &own_[idx(x, y) * kOwn];
    double ownW = o[3];
    double q = o[4 + c] - o[c] * o[c] / ownW;
    const double* n = &norm_[idx(x, y) * 5];
    // Cancellation can leave a tiny negative Q for a constant pixel.
    return std::max(q, 0.0) / double(p - 1) * n[4] / (n[3] * n[3]);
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
    if (passes_[idx(x, y)] < 2) return std::numeric_limits<double>::quiet_NaN();
    const double* a = &norm_[idx(x, y) * 5];
    double e = 0;
    for (int c = 0; c < 3; ++c) {
        double v = variance(x, y, c);
        double m = a[c] / a[3];
        // E[m²] = μ² + v: m² − v is the unbiased estimate of μ² in the denominator.
        e += v / std::max(m * m - v + 0.01, 0.5 * (m * m + 0.01));
    }
    return e / 3;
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
        if (n != expected) throwError("estimator state: an array of {} where {} are due", n, expected);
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
constexpr uint32_t kVersion = 1;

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
    w.vec(own_), w.vec(passes_), w.vec(norm_);
    w.pod(uint64_t(tiles_.size()));
    for (const TileSums& t : tiles_) {
        putRect(w, t.tile), putRect(w, t.region);
        w.pod(t.spp);
        w.vec(t.rgbw);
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
    acc_.setInvalidSamples(r.pod<uint64_t>());
    r.vec(acc_.sums(), px * 4);
    r.vec(acc_.counts(), px);
    r.vec(own_, px * kOwn);
    r.vec(passes_, px);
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
        if (!tileIndex_.try_emplace({t.tile.x0, t.tile.y0}, tiles_.size()).second)
            throwError("estimator state with a tile twice");
        tiles_.push_back(std::move(t));
    }
    if (!r.atEnd()) throwError("estimator state has trailing bytes");
}

}  // namespace tessera
