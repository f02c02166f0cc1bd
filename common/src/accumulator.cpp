#include "tessera/accumulator.h"

#include <utility>

#include "tessera/error.h"
#include "tessera/prefetch.h"

namespace tessera {

void Accumulator::reset(int width, int height) {
    w_ = width;
    h_ = height;
    sum_.assign(size_t(width) * height * 4, 0.0);
    count_.assign(size_t(width) * height, 0u);
    invalid_ = 0;
}

void Accumulator::add(const WeightedTile& t) {
    if (t.imageWidth != w_ || t.imageHeight != h_)
        throwError("tile of a {}x{} image added to a {}x{} accumulator", t.imageWidth,
                   t.imageHeight, w_, h_);
    if (!Rect{0, 0, w_, h_}.contains(t.region)) throwError("tile lies outside the image");
    for (int y = t.region.y0; y < t.region.y1; ++y) {
        size_t src = t.index(t.region.x0, y);
        size_t dst = size_t(y) * w_ + t.region.x0;
        if (y + 1 < t.region.y1) {
            prefetchSpan(&sum_[(dst + size_t(w_)) * 4],
                         size_t(t.region.width()) * 4 * sizeof(double));
            prefetchSpan(&count_[dst + size_t(w_)], size_t(t.region.width()) * sizeof(uint32_t));
        }
        for (int x = t.region.x0; x < t.region.x1; ++x, ++src, ++dst) {
            for (int c = 0; c < 4; ++c) sum_[dst * 4 + c] += double(t.rgbw[src * 4 + c]);
            count_[dst] += t.count[src];
        }
    }
    invalid_ += t.invalidSamples;
}

Image Accumulator::resolve() const {
    Image img(w_, h_);
    for (size_t i = 0; i < size_t(w_) * h_; ++i) {
        double w = sum_[i * 4 + 3];
        for (int c = 0; c < 3; ++c) img.rgb[i * 3 + c] = w != 0 ? float(sum_[i * 4 + c] / w) : 0.0f;
    }
    return img;
}

Accumulator Accumulator::since(const Accumulator& earlier) const {
    if (earlier.w_ != w_ || earlier.h_ != h_)
        throwError("a {}x{} accumulator compared with a {}x{} one", earlier.w_, earlier.h_, w_, h_);
    Accumulator d = *this;
    for (size_t i = 0; i < d.sum_.size(); ++i) d.sum_[i] -= earlier.sum_[i];
    for (size_t i = 0; i < d.count_.size(); ++i) d.count_[i] -= earlier.count_[i];
    d.invalid_ -= earlier.invalid_;
    return d;
}

void Accumulator::restore(std::vector<double> sums, std::vector<uint32_t> counts,
                          uint64_t invalid) {
    const size_t px = size_t(w_) * size_t(h_);
    if (sums.size() != px * 4 || counts.size() != px)
        throwError("an accumulator state of {} sums and {} counts for {} pixels", sums.size(),
                   counts.size(), px);
    sum_ = std::move(sums);
    count_ = std::move(counts);
    invalid_ = invalid;
}

uint64_t Accumulator::totalSamples() const {
    uint64_t n = 0;
    for (uint32_t c : count_) n += c;
    return n;
}

}  // namespace tessera
