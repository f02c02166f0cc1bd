// Adding one camera sample to a weighted tile through the separable reconstruction filter.
#pragma once

#include <algorithm>
#include <cmath>

#include "tessera/render/core/vector.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/weighted_tile.h"

namespace tessera {

// The sample's weight over every pixel of the tile that the filter reaches: weight(d) is the
// filter's value at offset d along one axis.
template <class Weight>
void splatWith(WeightedTile& out, float radius, Point2f pos, const Color3f& L, Weight&& weight) {
    float cx = pos.x - 0.5f, cy = pos.y - 0.5f;
    int xa = std::max(out.region.x0, int(std::ceil(cx - radius)));
    int xb = std::min(out.region.x1 - 1, int(std::floor(cx + radius)));
    int ya = std::max(out.region.y0, int(std::ceil(cy - radius)));
    int yb = std::min(out.region.y1 - 1, int(std::floor(cy + radius)));
    float wx[64];
    int nx = std::min(xb - xa + 1, 64);
    for (int i = 0; i < nx; ++i) wx[i] = weight(float(xa + i) - cx);
    for (int y = ya; y <= yb; ++y) {
        float wy = weight(float(y) - cy);
        if (wy == 0) continue;
        float* row = &out.rgbw[out.index(xa, y) * 4];
        for (int i = 0; i < nx; ++i) {
            float w = wx[i] * wy;
            if (w == 0) continue;
            row[4 * i + 0] += w * L.r;
            row[4 * i + 1] += w * L.g;
            row[4 * i + 2] += w * L.b;
            row[4 * i + 3] += w;
        }
    }
}

// Pixel centres are at integer + 0.5; the filter's support is `radius` pixels.
inline void splat(WeightedTile& out, const ReconstructionFilter& f, float radius, Point2f pos,
                  const Color3f& L) {
    // The box's weights inline, without a virtual call per pixel and axis (the same values).
    if (f.shape().type == FilterType::Box)
        return splatWith(out, radius, pos, L,
                         [radius](float d) { return filter_weight::box(d, radius); });
    splatWith(out, radius, pos, L, [&f](float d) { return f.eval(d); });
}

}  // namespace tessera
