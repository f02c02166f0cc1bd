// Adding one camera sample to a weighted tile through the separable reconstruction filter.
#pragma once

#include <algorithm>
#include <cmath>

#include "tessera/render/core/vector.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

namespace tessera {

// The smallest integer at least v and the largest at most v, for film coordinates (well
// inside int's range): std::ceil and std::floor's results, without their expansion on
// baseline x86-64, which has no rounding instruction.
inline int ceilToInt(float v) {
    const int i = int(v);
    return i + (float(i) < v ? 1 : 0);
}
inline int floorToInt(float v) {
    const int i = int(v);
    return i - (float(i) > v ? 1 : 0);
}

// The sample's weight over every pixel of the tile that the filter reaches:
// row(first, c, n, w) fills w[i] with the filter's value at offset float(first + i) - c
// along one axis (ReconstructionFilter::evalRow).
template <class Row>
void splatWith(WeightedTile& out, float radius, Point2f pos, const Color3f& L, Row&& row) {
    static_assert(2 * kMaxFilterRadius + 2 <= 64, "a filter's row fits the weight arrays");
    const float cx = pos.x - 0.5f, cy = pos.y - 0.5f;
    const int xa = std::max(out.region.x0, ceilToInt(cx - radius));
    const int xb = std::min(out.region.x1 - 1, floorToInt(cx + radius));
    const int ya = std::max(out.region.y0, ceilToInt(cy - radius));
    const int yb = std::min(out.region.y1 - 1, floorToInt(cy + radius));
    const int nx = std::min(xb - xa + 1, 64), ny = std::min(yb - ya + 1, 64);
    if (nx <= 0 || ny <= 0) return;
    auto add = [&L](float* px, float w) {
        px[0] += w * L.r;
        px[1] += w * L.g;
        px[2] += w * L.b;
        px[3] += w;
    };
    // One pixel (a box filter's every sample but those on a pixel's edge): no row arrays.
    if (nx == 1 && ny == 1) {
        float wx = 0, wy = 0;
        row(xa, cx, 1, &wx);
        row(ya, cy, 1, &wy);
        if (const float w = wx * wy; w != 0) add(&out.rgbw[out.index(xa, ya) * 4], w);
        return;
    }
    float wx[64], wy[64];
    row(xa, cx, nx, wx);
    row(ya, cy, ny, wy);
    for (int j = 0; j < ny; ++j) {
        const float v = wy[j];
        if (v == 0) continue;
        float* px = &out.rgbw[out.index(xa, ya + j) * 4];
        for (int i = 0; i < nx; ++i)
            if (const float w = wx[i] * v; w != 0) add(px + 4 * i, w);
    }
}

// Pixel centres are at integer + 0.5; the filter's support is `radius` pixels.
inline void splat(WeightedTile& out, const ReconstructionFilter& f, float radius, Point2f pos,
                  const Color3f& L) {
    // The box's weights inline (the same values): its row is too short to pay for the
    // virtual evalRow call.
    if (f.shape().type == FilterType::Box)
        return splatWith(out, radius, pos, L, [radius](int first, float c, int n, float* w) {
            for (int i = 0; i < n; ++i) w[i] = filter_weight::box(float(first + i) - c, radius);
        });
    splatWith(out, radius, pos, L,
              [&f](int first, float c, int n, float* w) { f.evalRow(first, c, n, w); });
}

}  // namespace tessera
