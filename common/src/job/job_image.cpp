#include "tessera/job/job_image.h"

#include <cstring>

#include "tessera/error.h"

namespace tessera::job {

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

std::string JobImage::save() const {
    const Accumulator& acc = merged_.accumulator();
    Writer w;
    w.pod(kMagic), w.pod(kVersion);
    w.pod(int32_t(width())), w.pod(int32_t(height()));
    w.pod(uint64_t(acc.invalidSamples()));
    w.vec(acc.sums()), w.vec(acc.counts());
    w.vec(estimate_.own()), w.vec(estimate_.passCounts()), w.vec(estimate_.groupCounts());
    w.vec(merged_.normalisedSums());
    w.pod(uint64_t(merged_.tiles().size()));
    for (const MergeBuffer::TileSums& t : merged_.tiles()) {
        putRect(w, t.tile), putRect(w, t.region);
        w.pod(t.spp);
        w.vec(t.rgbw);
        const ErrorEstimator::TileGroups& g = estimate_.groupsOf(t.tile);
        w.pod(g.standalone);
        w.pod(uint64_t(g.open.size()));
        for (const auto& [block, o] : g.open) {
            w.pod(block), w.pod(o.samples), w.pod(o.half);
            w.vec(o.sums);
        }
    }
    return std::move(w.out);
}

void JobImage::load(const std::string& bytes) {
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
    merged_.accumulator().restore(std::move(sums), std::move(counts), invalid);
    r.vec(estimate_.own(), px * 16);
    r.vec(estimate_.passCounts(), px);
    r.vec(estimate_.groupCounts(), px * 2);
    r.vec(merged_.normalisedSums(), px * 5);
    auto n = r.pod<uint64_t>();
    if (n > px) throwError("estimator state with {} tiles for {} pixels", n, px);
    const Rect whole{0, 0, w, h};
    for (uint64_t i = 0; i < n; ++i) {
        MergeBuffer::TileSums t;
        t.tile = getRect(r);
        t.region = getRect(r);
        if (t.tile.empty() || !whole.contains(t.region) || !t.region.contains(t.tile))
            throwError("estimator state with a bad tile rectangle");
        t.spp = r.pod<uint64_t>();
        r.vec(t.rgbw, size_t(t.region.area()) * 4);
        ErrorEstimator::TileGroups& g = estimate_.groupsOf(t.tile);
        g.tile = t.tile;
        g.standalone = r.pod<uint64_t>();
        auto groups = r.pod<uint64_t>();
        if (groups > (uint64_t(1) << 20)) throwError("estimator state with {} open groups", groups);
        for (uint64_t k = 0; k < groups; ++k) {
            auto block = r.pod<uint64_t>();
            ErrorEstimator::OpenGroup o;
            o.samples = r.pod<uint64_t>();
            o.half = r.pod<uint32_t>();
            if (o.half > 1) throwError("estimator state with a bad group");
            r.vec(o.sums, size_t(t.tile.area()) * 4);
            if (!g.open.emplace(block, std::move(o)).second)
                throwError("estimator state with a group twice");
        }
        merged_.restoreTile(std::move(t));
    }
    if (!r.atEnd()) throwError("estimator state has trailing bytes");
}

}  // namespace tessera::job
