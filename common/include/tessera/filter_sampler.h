// Filter importance sampling, for a filter with `importance` set (FilterShape): each camera
// sample's film offset from its pixel centre is drawn from the reconstruction filter itself,
// and the sample counts in its own pixel only, with
// the weight f(x)·f(y) / (p(x)·p(y)·F²) (F = ∫f). The pixel's value is Σ w·L / n over its n
// samples, whose expectation is the filtered image ∫∫ f·L / F², the same image a splatting
// film converges to. Each pixel then holds only its own samples, so a stratified sampler's
// samples of one pixel stay stratified in the pixel's estimate, and a tile needs no border;
// but a bright sample in the filter's tail counts with weight about 1 rather than f, so at
// equal spp the error is higher than splatting's with any filter wider than a pixel
// (docs/convergence.md), which is why splatting is the default.
//
// Separable: one 1-D sampler serves both axes. The density is |f| interpolated linearly
// between 257 evenly spaced points (exact for box and tent, within a fraction of a per cent
// of the Gaussian and the Mitchell cubic); the weight divides by that density exactly, so
// the estimate is unbiased whatever the table's error, and the weight's expectation is 1.
//
// What a pixel divides by (FilmSample::norm, film_sample.h): for a non-negative filter the
// sum of its samples' weights, as pbrt-v4's film does, which renders a flat region exactly;
// for a filter with negative lobes (mitchell) its count of samples (each weight's
// expectation), since there Σ w of a few samples can come arbitrarily close to zero. The
// second is unbiased but keeps a little noise on flat regions (a negative sample lowers the
// pixel's mean).
#pragma once

#include <array>

#include "tessera/filter_shape.h"

namespace tessera {

class FilterSampler {
public:
    static constexpr int kBins = 256;

    explicit FilterSampler(const FilterShape& s);

    struct Sample {
        float offset;  // from the pixel centre, in [-radius, radius]
        float weight;  // f(offset) / (pdf(offset) · ∫f): expectation 1 over u
    };
    // u in [0, 1).
    Sample sample(float u) const;
    // The density sample() draws offsets with (0 outside the support).
    float pdf(float x) const;

    // Bounds of the 1-D weight over the support, with a margin of a thousandth
    // (minWeight() < 0 for filters with negative lobes).
    float minWeight() const { return minWeight_; }
    float maxWeight() const { return maxWeight_; }
    bool negativeLobes() const { return minWeight_ < 0; }
    const FilterShape& shape() const { return shape_; }

private:
    float weightAt(float x, float density) const;

    FilterShape shape_;
    filter_weight::Gaussian gaussian_;  // its shift computed once
    bool box_ = false;
    float radius_ = 0, binWidth_ = 0, invIntegral_ = 0, invMass_ = 0;
    std::array<float, kBins + 1> value_{};  // |f| at the bin edges
    std::array<float, kBins + 1> cdf_{};    // of the bins' masses, cdf_[kBins] = 1
    float minWeight_ = 1, maxWeight_ = 1;
};

}  // namespace tessera
