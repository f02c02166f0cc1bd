#include "tessera/job/merge_buffer.h"

#include "tessera/error.h"
#include "tessera/prefetch.h"

namespace tessera::job {

void MergeBuffer::reset(int width, int height) {
    acc_.reset(width, height);
    tiles_.clear();
    tileIndex_.clear();
    norm_.assign(size_t(width) * height * 5, 0.0);
}

void MergeBuffer::check(const WeightedTile& t) const {
    if (!t.region.contains(t.tile)) throwError("tile rectangle lies outside its region");
    if (auto known = tileIndex_.find({t.tile.x0, t.tile.y0}); known != tileIndex_.end()) {
        const TileSums& ts = tiles_[known->second];
        if (!(ts.tile == t.tile) || !(ts.region == t.region))
            throwError("tile at ({}, {}) added with two different rectangles", t.tile.x0,
                       t.tile.y0);
    }
}

void MergeBuffer::add(const WeightedTile& t) {
    check(t);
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
    for (int y = ts.region.y0; y < ts.region.y1; ++y) {
        if (y + 1 < ts.region.y1)
            prefetchSpan(&norm_[(size_t(y + 1) * size_t(width()) + size_t(ts.region.x0)) * 5],
                         size_t(ts.region.width()) * 5 * sizeof(double));
        for (int x = ts.region.x0; x < ts.region.x1; ++x) {
            size_t k = t.index(x, y) * 4;
            double* n = &norm_[(size_t(y) * size_t(width()) + size_t(x)) * 5];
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
    }
}

std::optional<Rect> MergeBuffer::regionOf(const Rect& tile) const {
    auto it = tileIndex_.find({tile.x0, tile.y0});
    if (it == tileIndex_.end()) return std::nullopt;
    return tiles_[it->second].region;
}

Image MergeBuffer::resolve() const {
    Image img(width(), height());
    for (size_t i = 0; i < size_t(width()) * height(); ++i) {
        const double* n = &norm_[i * 5];
        for (int c = 0; c < 3; ++c) img.rgb[i * 3 + c] = n[3] != 0 ? float(n[c] / n[3]) : 0.0f;
    }
    return img;
}

void MergeBuffer::restoreTile(TileSums t) {
    if (!tileIndex_.try_emplace({t.tile.x0, t.tile.y0}, tiles_.size()).second)
        throwError("estimator state with a tile twice");
    tiles_.push_back(std::move(t));
}

}  // namespace tessera::job
