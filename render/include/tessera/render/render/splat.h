// Adding one camera sample to a weighted tile through the separable reconstruction filter.
#pragma once

#include <algorithm>
#include <cmath>

#include "tessera/render/core/vector.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/weighted_tile.h"

namespace tessera {

// Pixel centres are at integer + 0.5; the filter's support is `radius` pixels.
inline void splat(WeightedTile& out, const ReconstructionFilter& f, float radius, Point2f pos,
                  const Color3f& L) {
    float cx = pos.x - 0.5f, cy = pos.y - 0.5f;
    if (f.shape().type == FilterType::Box && radius == 0.5f) {
        // Exactly one pixel per axis is within [-0.5, 0.5) of the sample, with weight 1:
        // the loop below would find the same one, at a few times the cost.
        int x = int(std::ceil(cx - 0.5f)), y = int(std::ceil(cy - 0.5f));
        if (x < out.region.x0 || x >= out.region.x1 || y < out.region.y0 || y >= out.region.y1)
            return;
        float* px = &out.rgbw[out.index(x, y) * 4];
        px[0] += L.r;
        px[1] += L.g;
        px[2] += L.b;
        px[3] += 1.0f;
        return;
    }
    int xa = std::max(out.region.x0, int(std::ceil(cx - radius)));
    int xb = std::min(out.region.x1 - 1, int(std::floor(cx + radius)));
    int ya = std::max(out.region.y0, int(std::ceil(cy - radius)));
    int yb = std::min(out.region.y1 - 1, int(std::floor(cy + radius)));
    float wx[64];
    int nx = std::min(xb - xa + 1, 64);
    for (int i = 0; i < nx; ++i) wx[i] = f.eval(float(xa + i) - cx);
    for (int y = ya; y <= yb; ++y) {
        float wy = f.eval(float(y) - cy);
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

}  // namespace tessera
