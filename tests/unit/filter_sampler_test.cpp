// Filter importance sampling (tessera/filter_sampler.h): the drawn offsets follow the stated
// density, the weighted mean of any function of the offset is its filtered value (the
// estimator is unbiased), every weight lies within the bounds the coordinator checks tiles
// against, and non-negative filters give positive weights near 1.
#include "tessera/filter_sampler.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace tessera {
namespace {

FilterShape shapeOf(FilterType t, std::vector<std::pair<const char*, float>> params = {}) {
    FilterShape s = defaultFilterShape(t);
    s.importance = true;
    for (auto [name, v] : params) *filterParameter(s, name) = v;
    return s;
}

// Midpoint rule over the support.
double integrate(const FilterShape& s, const std::function<double(double)>& g) {
    constexpr int n = 1 << 18;
    const double h = 2.0 * s.radius / n;
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += g(-s.radius + (i + 0.5) * h);
    return sum * h;
}

void TestFilterSampler(const FilterShape& s, const std::string& name) {
    SCOPED_TRACE(name);
    const FilterSampler fs(s);
    const double r = s.radius;
    EXPECT_NEAR(integrate(s, [&](double x) { return fs.pdf(float(x)); }), 1.0, 1e-4);

    // Stratified draws: their empirical distribution is the density's CDF.
    constexpr int n = 1 << 16;
    std::vector<FilterSampler::Sample> draws(n);
    for (int i = 0; i < n; ++i) draws[i] = fs.sample((float(i) + 0.5f) / n);
    for (double q : {-0.75, -0.4, -0.1, 0.0, 0.2, 0.55, 0.9}) {
        const double x = q * r;
        const double want = integrate(s, [&](double t) { return t < x ? fs.pdf(float(t)) : 0; });
        int below = 0;
        for (const auto& d : draws) below += d.offset < x;
        EXPECT_NEAR(double(below) / n, want, 1e-4 + 2.0 / n) << "CDF at " << x;
    }

    // The weighted mean of g(offset) is ∫ f·g / ∫ f: the filtered value of g.
    const double F = integrate(s, [&](double x) { return filterWeight(s, float(x)); });
    const std::vector<std::pair<const char*, std::function<double(double)>>> gs = {
        {"1", [](double) { return 1.0; }},
        {"x^2", [](double x) { return x * x; }},
        {"cos 3x", [](double x) { return std::cos(3 * x); }},
        {"x > 0.3r", [r](double x) { return x > 0.3 * r ? 1.0 : 0.0; }},
    };
    for (const auto& [what, g] : gs) {
        double mean = 0;
        for (const auto& d : draws) mean += d.weight * g(d.offset);
        mean /= n;
        const double want =
            integrate(s, [&](double x) { return filterWeight(s, float(x)) * g(x); }) / F;
        EXPECT_NEAR(mean, want, 2e-3) << "g = " << what;
    }

    // Offsets inside the support; weights within the sampler's bounds, and their products
    // within the bounds a tile is checked against.
    const FilterBounds b = filterBounds(s);
    float lo = INFINITY, hi = -INFINITY;
    for (const auto& d : draws) {
        ASSERT_GE(d.offset, -r);
        ASSERT_LE(d.offset, r);
        ASSERT_TRUE(std::isfinite(d.weight));
        if (d.weight == 0) continue;  // a support end or a zero crossing
        lo = std::min(lo, d.weight);
        hi = std::max(hi, d.weight);
    }
    EXPECT_GE(lo, fs.minWeight());
    EXPECT_LE(hi, fs.maxWeight());
    for (float a : {lo, hi})
        for (float c : {lo, hi}) {
            EXPECT_GE(a * c, b.weightMin);
            EXPECT_LE(a * c, b.weightMax);
        }
    EXPECT_EQ(fs.negativeLobes(), s.type == FilterType::Mitchell);
    EXPECT_EQ(b.weightMin < 0, fs.negativeLobes());
    EXPECT_TRUE(b.importance);
    EXPECT_EQ(b.border, 0);
    if (!fs.negativeLobes()) {
        // A non-negative filter's density is its own shape up to the table's error.
        EXPECT_GT(lo, 0.9f);
        EXPECT_LT(hi, 1.1f);
    }
    if (s.type == FilterType::Gaussian && s.stddev >= 0.5f) {
        EXPECT_GT(lo, 0.995f);
        EXPECT_LT(hi, 1.005f);
    }
    if (s.type == FilterType::Box) {
        EXPECT_TRUE(lo == 1.0f && hi == 1.0f);
    }
}

TEST(FilterSampler, Box) { TestFilterSampler(shapeOf(FilterType::Box), "box"); }
TEST(FilterSampler, WideBox) {
    TestFilterSampler(shapeOf(FilterType::Box, {{"radius", 1.0f}}), "box r=1");
}
TEST(FilterSampler, Tent) { TestFilterSampler(shapeOf(FilterType::Tent), "tent"); }
TEST(FilterSampler, WideTent) {
    TestFilterSampler(shapeOf(FilterType::Tent, {{"radius", 2.5f}}), "tent r=2.5");
}
TEST(FilterSampler, Gaussian) { TestFilterSampler(shapeOf(FilterType::Gaussian), "gaussian"); }
TEST(FilterSampler, WideGaussian) {
    TestFilterSampler(shapeOf(FilterType::Gaussian, {{"radius", 3.0f}, {"stddev", 1.25f}}),
                      "gaussian r=3 s=1.25");
}
TEST(FilterSampler, NarrowGaussian) {
    TestFilterSampler(shapeOf(FilterType::Gaussian, {{"radius", 2.0f}, {"stddev", 0.1f}}),
                      "gaussian r=2 s=0.1");
}
TEST(FilterSampler, Mitchell) { TestFilterSampler(shapeOf(FilterType::Mitchell), "mitchell"); }
TEST(FilterSampler, CatmullRom) {
    TestFilterSampler(shapeOf(FilterType::Mitchell, {{"radius", 1.5f}, {"B", 0.0f}, {"C", 0.5f}}),
                      "mitchell r=1.5 B=0 C=0.5");
}

// The ends of u's range stay inside the support with finite weights.
TEST(FilterSampler, ExtremeDraws) {
    for (FilterType t :
         {FilterType::Box, FilterType::Tent, FilterType::Gaussian, FilterType::Mitchell}) {
        const FilterShape s = defaultFilterShape(t);
        const FilterSampler fs(s);
        for (float u : {0.0f, 1e-30f, 0.5f, 0x1.fffffep-1f, 1.0f, -0.0f}) {
            const auto d = fs.sample(u);
            EXPECT_GE(d.offset, -s.radius) << filterTypeName(t) << " u " << u;
            EXPECT_LE(d.offset, s.radius) << filterTypeName(t) << " u " << u;
            EXPECT_TRUE(std::isfinite(d.weight)) << filterTypeName(t) << " u " << u;
        }
    }
}

}  // namespace
}  // namespace tessera
