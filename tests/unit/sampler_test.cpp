// The samplers: pure functions of (seed, pixel, sample index, dimension); the batched draw
// equals the scalar one.
#include "tessera/render/samplers/sampler.h"

#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "tessera/render/core/sampler_rng.h"

namespace tessera {
namespace {

std::unique_ptr<Sampler> makeSampler(int spp = 4) {
    PropertyList p;
    p.setInteger("sampleCount", spp);
    auto obj = ObjectFactory::create("sampler/independent", p);
    return std::static_pointer_cast<Sampler>(obj)->clone();
}

std::vector<float> draw(Sampler& s, uint64_t seed, uint32_t x, uint32_t y, uint64_t i, int n = 8) {
    s.startSample(seed, x, y, i);
    std::vector<float> v;
    for (int k = 0; k < n / 2; ++k) {
        v.push_back(s.next1D());
        Point2f p = s.next2D();
        v.push_back(p.x);
        v.push_back(p.y);
    }
    return v;
}

TEST(Sampler, SampleCount) { EXPECT_EQ(makeSampler(7)->sampleCount(), 7u); }

TEST(Sampler, SameKeySameNumbersWhateverCameBefore) {
    auto a = makeSampler(), b = makeSampler();
    auto ref = draw(*a, 42, 3, 9, 17);
    // b has drawn other samples first, and a clone is used.
    draw(*b, 1, 2, 3, 4, 50);
    draw(*b, 42, 3, 9, 16);
    EXPECT_EQ(draw(*b, 42, 3, 9, 17), ref);
    auto c = b->clone();
    EXPECT_EQ(draw(*c, 42, 3, 9, 17), ref);
    // And restarting the same sample resets the dimension counter.
    EXPECT_EQ(draw(*a, 42, 3, 9, 17), ref);
}

TEST(Sampler, DifferentKeysDifferentNumbers) {
    auto s = makeSampler();
    auto ref = draw(*s, 42, 3, 9, 17);
    EXPECT_NE(draw(*s, 43, 3, 9, 17), ref);
    EXPECT_NE(draw(*s, 42, 4, 9, 17), ref);
    EXPECT_NE(draw(*s, 42, 9, 3, 17), ref);  // x and y are not interchangeable
    EXPECT_NE(draw(*s, 42, 3, 9, 18), ref);
    // Dimensions within one sample differ from each other.
    std::set<float> distinct(ref.begin(), ref.end());
    EXPECT_EQ(distinct.size(), ref.size());
}

TEST(Sampler, UnitIntervalAndRoughlyUniform) {
    auto s = makeSampler();
    double sum = 0, sum2 = 0;
    const int n = 200000;
    int k = 0;
    for (uint32_t px = 0; px < 100; ++px)
        for (uint64_t i = 0; i < uint64_t(n / 100); ++i) {
            s->startSample(7, px, 0, i);
            float u = s->next1D();
            ASSERT_GE(u, 0.0f);
            ASSERT_LT(u, 1.0f);
            sum += u;
            sum2 += u * u;
            ++k;
        }
    // Mean 1/2 and variance 1/12; 6 standard errors (fixed seed, deterministic).
    double mean = sum / k, var = sum2 / k - mean * mean;
    EXPECT_NEAR(mean, 0.5, 6 * std::sqrt(1.0 / 12 / k));
    EXPECT_NEAR(var, 1.0 / 12, 6 * std::sqrt(1.0 / 180 / k));
}

TEST(Sampler, ToUnitFloatNeverReachesOne) {
    EXPECT_LT(toUnitFloat(~uint64_t(0)), 1.0f);
    EXPECT_EQ(toUnitFloat(0), 0.0f);
}

TEST(Sampler, BadSampleCount) {
    PropertyList p;
    p.setInteger("sampleCount", 0);
    EXPECT_THROW(ObjectFactory::create("sampler/independent", p), SceneError);
}

std::shared_ptr<Sampler> makeNamed(const std::string& name, int replicate = -1) {
    PropertyList p;
    p.setInteger("sampleCount", 16);
    if (replicate >= 0) p.setInteger("replicate", replicate);
    return std::static_pointer_cast<Sampler>(ObjectFactory::create("sampler/" + name, p));
}

TEST(Sampler, BatchEqualsScalarForEverySampler) {
    for (auto s : {makeNamed("independent"), makeNamed("sobol"), makeNamed("sobol", 0),
                   makeNamed("sobol", 1), makeNamed("zsobol"), makeNamed("zsobol", 1)}) {
        // Lanes in a scrambled order, each starting at its own dimension, odd ones included.
        const uint32_t n = 37, count = 7;
        std::vector<SampleId> ids(n);
        std::vector<uint32_t> first(n), lanes;
        for (uint32_t i = 0; i < n; ++i) {
            ids[i] =
                makeSampleId(9, i % 5, i / 5, uint64_t(i) * 13 + (uint64_t(1) << 33) * (i % 2));
            first[i] = (i * 7) % 11;
        }
        for (uint32_t i = 0; i < n; i += 2) lanes.push_back((i * 17) % n);
        s->prepare(ids.data(), lanes.data(), uint32_t(lanes.size()));
        std::vector<float> out(size_t(n) * count, -1.0f);
        s->values(ids.data(), first.data(), lanes.data(), uint32_t(lanes.size()), count,
                  out.data());
        for (uint32_t l : lanes)
            for (uint32_t j = 0; j < count; ++j)
                ASSERT_EQ(out[size_t(l) * count + j], s->value(ids[l], first[l] + j))
                    << s->pluginName() << " lane " << l << " dimension " << first[l] + j;
    }
}

TEST(Sampler, SobolIsAPureFunctionOfItsKey) {
    auto s = makeNamed("sobol");
    SampleId id = makeSampleId(42, 3, 9, 17);
    float v = s->value(id, 5);
    EXPECT_EQ(s->clone()->value(id, 5), v);
    EXPECT_NE(s->value(makeSampleId(43, 3, 9, 17), 5), v);
    EXPECT_NE(s->value(makeSampleId(42, 9, 3, 17), 5), v);
    EXPECT_NE(s->value(id, 4), v);
    // The next replicate is another randomisation: sample 17 + 32 differs from sample 17.
    EXPECT_NE(s->value(makeSampleId(42, 3, 9, 17 + 32), 5), v);
    EXPECT_EQ(s->replicate(), 32u);
    EXPECT_EQ(makeNamed("sobol", 0)->replicate(), 0u);
    EXPECT_EQ(makeNamed("independent")->replicate(), 1u);
    EXPECT_EQ(s->sampleCount(), 16u);
}

TEST(Sampler, SobolRejectsBadReplicates) {
    for (int r : {-1, 3, 48}) {
        PropertyList p;
        p.setInteger("replicate", r);
        EXPECT_THROW(ObjectFactory::create("sampler/sobol", p), SceneError) << r;
    }
}

}  // namespace
}  // namespace tessera
