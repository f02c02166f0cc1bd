// A camera sample's place on the film, drawn from the reconstruction filter around its pixel's
// centre (tessera/filter_sampler.h), and adding its radiance to the pixel's weighted sums.
#pragma once

#include <cstdint>

#include "tessera/filter_sampler.h"
#include "tessera/render/core/vector.h"
#include "tessera/weighted_tile.h"

namespace tessera {

struct FilmSample {
    Point2f pos;   // film position in pixels (pixel centres at integer + 0.5)
    float weight;  // the filter's weight over the offset's density (expectation 1)
    float norm;    // what the sample adds to its pixel's Σ w (FilterSampler: weight or 1)
};

inline FilmSample sampleFilm(const FilterSampler& f, uint32_t px, uint32_t py, float ux, float uy) {
    const FilterSampler::Sample sx = f.sample(ux), sy = f.sample(uy);
    const float w = sx.weight * sy.weight;
    return {Point2f(float(px) + 0.5f + sx.offset, float(py) + 0.5f + sy.offset), w,
            f.negativeLobes() ? 1.0f : w};
}

// Σ w·L gathers the weighted radiance and Σ w the sample's norm.
inline void addSample(WeightedTile& out, uint32_t px, uint32_t py, float weight, float norm,
                      const Color3f& L) {
    float* p = &out.rgbw[out.index(int(px), int(py)) * 4];
    p[0] += weight * L.r;
    p[1] += weight * L.g;
    p[2] += weight * L.b;
    p[3] += norm;
}

}  // namespace tessera
