// Filter importance sampling (filter_sampler.h).
#include "tessera/filter_sampler.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tessera {

namespace {

// ∫f over the support, by the midpoint rule on a grid far finer than the table.
double integral(const FilterShape& s) {
    constexpr int kSteps = 1 << 14;
    const double h = 2.0 * s.radius / kSteps;
    double sum = 0;
    for (int i = 0; i < kSteps; ++i) sum += filterWeight(s, float(-s.radius + (i + 0.5) * h));
    return sum * h;
}

// t in [0, 1] with density proportional to (1 - t)·a + t·c, from u in [0, 1): the inverse
// of the linear density's CDF, in the form without cancellation.
float sampleLinear(float u, float a, float c) {
    if (a == c) return u;
    const float den = a + std::sqrt(std::max(0.0f, (1 - u) * a * a + u * c * c));
    return den > 0 ? std::min(1.0f, u * (a + c) / den) : 0.0f;
}

}  // namespace

FilterSampler::FilterSampler(const FilterShape& s)
    : shape_(s), gaussian_(s.radius, s.stddev), box_(s.type == FilterType::Box), radius_(s.radius) {
    binWidth_ = 2 * radius_ / kBins;
    invIntegral_ = float(1.0 / integral(s));
    if (box_) {
        invIntegral_ = 1.0f / (2 * radius_);
        return;  // uniform: density 1/(2r), weight exactly 1
    }
    for (int i = 0; i <= kBins; ++i)
        value_[i] = std::abs(filterWeight(s, -radius_ + float(i) * binWidth_));
    double mass = 0;
    for (int i = 0; i < kBins; ++i) {
        mass += 0.5 * double(value_[i] + value_[i + 1]) * binWidth_;
        cdf_[i + 1] = float(mass);
    }
    for (int i = 1; i <= kBins; ++i) cdf_[i] = float(cdf_[i] / mass);
    cdf_[kBins] = 1.0f;
    invMass_ = float(1.0 / mass);

    // The weight's extremes: at the table's points and finely between them.
    minWeight_ = std::numeric_limits<float>::infinity();
    maxWeight_ = -minWeight_;
    constexpr int kScan = 16 * kBins;
    for (int i = 0; i <= kScan; ++i) {
        const float x = -radius_ + 2 * radius_ * float(i) / kScan;
        const float p = pdf(x);
        // Points of no density are never drawn, and points of zero weight (the support's
        // ends, a lobe's zero crossing) bound nothing.
        if (!(p > 0) || filterWeight(s, x) == 0) continue;
        const float w = weightAt(x, p);
        minWeight_ = std::min(minWeight_, w);
        maxWeight_ = std::max(maxWeight_, w);
    }
    // A margin for the weight between the scan's points and for float rounding.
    minWeight_ -= 1e-3f * std::abs(minWeight_);
    maxWeight_ += 1e-3f * std::abs(maxWeight_);
}

float FilterSampler::pdf(float x) const {
    if (!(x >= -radius_ && x <= radius_)) return 0;
    if (box_) return invIntegral_;
    const float pos = (x + radius_) / binWidth_;
    const int b = std::min(kBins - 1, int(pos));
    const float t = pos - float(b);
    return ((1 - t) * value_[b] + t * value_[b + 1]) * invMass_;
}

float FilterSampler::weightAt(float x, float density) const {
    if (!(density > 0)) return 0.0f;
    const float f = shape_.type == FilterType::Gaussian ? gaussian_(x) : filterWeight(shape_, x);
    return f * invIntegral_ / density;
}

FilterSampler::Sample FilterSampler::sample(float u) const {
    u = std::clamp(u, 0.0f, 0x1.fffffep-1f);
    if (box_) return {(2 * u - 1) * radius_, 1.0f};
    // The bin with cdf_[b] <= u < cdf_[b + 1]: never one without mass.
    const int b = int(std::upper_bound(cdf_.begin(), cdf_.end(), u) - cdf_.begin()) - 1;
    const int bin = std::clamp(b, 0, kBins - 1);
    const float lo = cdf_[bin], hi = cdf_[bin + 1];
    const float uBin = hi > lo ? std::min((u - lo) / (hi - lo), 0x1.fffffep-1f) : 0.0f;
    const float a = value_[bin], c = value_[bin + 1];
    const float t = sampleLinear(uBin, a, c);
    const float x = -radius_ + (float(bin) + t) * binWidth_;
    const float density = ((1 - t) * a + t * c) * invMass_;
    return {x, weightAt(x, density)};
}

}  // namespace tessera
