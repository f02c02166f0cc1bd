// The guide of path_guided: its mapping of the sphere, the agreement of its sampling and its
// density, the order independence of its statistics and its bound in bytes.
#include "tessera/render/guiding/sd_tree.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "tessera/render/guiding/guide_config.h"

namespace tessera {
namespace {

Vector3f uniformDirection(std::mt19937& rng) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    return squareToDirection(Point2f(u(rng), u(rng)));
}

// Radiance arriving at points of the unit cube: a bright lobe around `peak` over a dim floor.
float radiance(const Vector3f& d, const Vector3f& peak) {
    float c = dot(d, peak);
    return 0.05f + (c > 0.9f ? 50.0f : 0.0f);
}

// Statistics of one iteration whose records see radiance() with uniform sampling (density
// 1 / 4 pi), `n` records at points spread over the cube.
void recordUniform(GuideStats& s, int n, uint32_t seed, const Vector3f& peak) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < n; ++i) {
        Point3f p(u(rng), u(rng), u(rng));
        Vector3f d = uniformDirection(rng);
        s.record(p, d, radiance(d, peak) / kInvFourPi);
    }
}

Guide trained(int iterations, int recordsPerIteration, const GuideParams& params) {
    const Vector3f peak = normalize(Vector3f(0.3f, -0.5f, 0.8f));
    Guide g = Guide::first();
    for (int k = 0; k < iterations; ++k) {
        auto s = GuideStats::next(g, params);
        recordUniform(*s, recordsPerIteration, uint32_t(k + 1), peak);
        g = learn(*s, double(1 << k), params);
    }
    return g;
}

TEST(SDTree, SquareMappingRoundTrips) {
    std::mt19937 rng(1);
    for (int i = 0; i < 10000; ++i) {
        Vector3f d = uniformDirection(rng);
        Vector3f back = squareToDirection(directionToSquare(d));
        ASSERT_NEAR(dot(d, back), 1.0f, 1e-5f) << i;
    }
}

// The mapping's arctangent agrees with libm's to a few float ulp of pi over every quadrant,
// the axes and the signed zeros.
TEST(SDTree, ItsArctangentIsLibms) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(-1, 1);
    double worst = 0;
    for (int i = 0; i < 1000000; ++i) {
        const float y = u(rng), x = u(rng);
        worst =
            std::max(worst, std::abs(double(guideAtan2(y, x)) - std::atan2(double(y), double(x))));
    }
    EXPECT_LT(worst, 1e-6) << worst;
    for (float y : {0.0f, -0.0f, 1.0f, -1.0f, 1e-30f, -1e-30f})
        for (float x : {0.0f, -0.0f, 1.0f, -1.0f, 1e-30f, -1e-30f})
            EXPECT_NEAR(guideAtan2(y, x), std::atan2(y, x), 1e-6) << y << " " << x;
}

TEST(SDTree, AnEmptyGuideHasNoDistribution) {
    Guide g = Guide::first();
    EXPECT_FALSE(g.hasEnergy(g.leafOf(Point3f(0.0f))));
    EXPECT_EQ(g.pdf(0, Vector3f(0, 0, 1)), 0.0f);
}

// pdf() integrates to one over the sphere, and sample() draws from it: the mean of 1 / pdf
// over its samples is the sphere's area, and the share of its samples in the bright lobe is
// the share of pdf's mass there.
TEST(SDTree, SamplingAgreesWithItsDensity) {
    GuideParams params;
    Guide g = trained(4, 200000, params);
    const uint32_t leaf = g.leafOf(Point3f(0.5f));
    ASSERT_TRUE(g.hasEnergy(leaf));
    const Vector3f peak = normalize(Vector3f(0.3f, -0.5f, 0.8f));
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const int n = 400000;
    double integral = 0, lobeMass = 0;
    for (int i = 0; i < n; ++i) {
        Vector3f d = uniformDirection(rng);
        double p = g.pdf(leaf, d) / kInvFourPi;
        integral += p;
        if (dot(d, peak) > 0.9f) lobeMass += p;
    }
    integral /= n;
    lobeMass /= n;
    EXPECT_NEAR(integral, 1.0, 0.02);
    double invPdf = 0, inLobe = 0;
    for (int i = 0; i < n; ++i) {
        float pdf = 0;
        Vector3f d = g.sample(leaf, Point2f(u(rng), u(rng)), pdf);
        ASSERT_GT(pdf, 0.0f) << i;
        ASSERT_NEAR(norm(d), 1.0f, 1e-4f);
        invPdf += 1.0 / pdf;
        if (dot(d, peak) > 0.9f) inLobe += 1;
    }
    EXPECT_NEAR(invPdf / n / (4 * kPi), 1.0, 0.02);
    EXPECT_NEAR(inLobe / n, lobeMass, 0.01);
    // It has learnt the lobe: most of the samples go there (it is 5% of the sphere).
    EXPECT_GT(inLobe / n, 0.6);
}

// The same records in any order, or split into two statistics added together, give the same
// guide to the bit.
TEST(SDTree, StatisticsDoNotDependOnOrder) {
    GuideParams params;
    Guide g = trained(2, 50000, params);
    const Vector3f peak = normalize(Vector3f(-0.7f, 0.1f, 0.2f));
    struct Rec {
        Point3f p;
        Vector3f d;
        float v;
    };
    std::vector<Rec> recs;
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < 100000; ++i) {
        Vector3f d = uniformDirection(rng);
        // Values over many magnitudes, so that rounding order would show in floats.
        float v = radiance(d, peak) * std::exp(20 * u(rng) - 10);
        recs.push_back({Point3f(u(rng), u(rng), u(rng)), d, v});
    }
    auto a = GuideStats::next(g, params);
    for (const Rec& r : recs) a->record(r.p, r.d, r.v);
    // c as the iteration's statistics, b as a render thread's copy of their layout.
    auto c = GuideStats::next(g, params);
    auto b = GuideStats::sameLayout(*c);
    EXPECT_EQ(b->bytes(), c->sameLayoutBytes());
    EXPECT_LT(c->sameLayoutBytes(), c->bytes());  // the copy carries no energy over
    std::shuffle(recs.begin(), recs.end(), rng);
    for (size_t i = 0; i < recs.size(); ++i)
        (i % 3 ? b : c)->record(recs[i].p, recs[i].d, recs[i].v);
    c->add(*b);
    // The bounds of the points too, to the bit.
    const Point3f alo = a->boundsLo(), ahi = a->boundsHi(), clo = c->boundsLo(),
                  chi = c->boundsHi();
    EXPECT_EQ(std::memcmp(&alo, &clo, sizeof alo), 0);
    EXPECT_EQ(std::memcmp(&ahi, &chi, sizeof ahi), 0);
    EXPECT_LT(alo.x, 0.01f);
    EXPECT_GT(ahi.x, 0.99f);
    Guide ga = learn(*a, 4, params), gc = learn(*c, 4, params);
    ASSERT_EQ(ga.spatialLeaves(), gc.spatialLeaves());
    ASSERT_EQ(ga.directionalNodes(), gc.directionalNodes());
    for (int i = 0; i < 20000; ++i) {
        Point3f p(u(rng), u(rng), u(rng));
        Vector3f d = uniformDirection(rng);
        uint32_t la = ga.leafOf(p);
        ASSERT_EQ(la, gc.leafOf(p));
        ASSERT_EQ(ga.pdf(la, d), gc.pdf(la, d)) << i;
    }
}

// Leaves with many records split; a tight bound in bytes stops them.
TEST(SDTree, SpatialLeavesSplitWithinTheBound) {
    GuideParams params;
    params.spatialThreshold = 1000;
    Guide g = trained(3, 100000, params);
    EXPECT_GT(g.spatialLeaves(), 16u);
    EXPECT_LE(g.bytes(), params.maxBytes);
    params.maxBytes = 64 << 10;
    Guide small = trained(3, 100000, params);
    EXPECT_GT(small.spatialLeaves(), 1u);
    EXPECT_LT(small.spatialLeaves(), g.spatialLeaves());
    EXPECT_LE(small.bytes(), params.maxBytes);
}

// A leaf learns the BSDF fraction whose estimated second moment is lowest: the guide's
// where the guide's density is the larger for the directions its vertices found light in, the
// BSDF's where the BSDF's is; too few records teach nothing.
TEST(SDTree, LeavesLearnTheirBsdfFraction) {
    GuideParams params;
    params.spatialThreshold = 1000;
    Guide g = trained(2, 100000, params);  // several spatial leaves
    auto s = GuideStats::next(g, params);
    for (int i = 0; i < 300; ++i) {
        s->recordFraction(Point3f(0.1f), 1.0f, 0.1f, 10.0f);  // the guide fits
        s->recordFraction(Point3f(0.9f), 1.0f, 10.0f, 0.1f);  // the BSDF fits
    }
    for (int i = 0; i < 10; ++i) s->recordFraction(Point3f(0.5f, 0.1f, 0.9f), 1.0f, 0.1f, 10.0f);
    ASSERT_NE(g.leafOf(Point3f(0.1f)), g.leafOf(Point3f(0.9f)));
    Guide l = learn(*s, 1, params);
    EXPECT_EQ(l.bsdfFraction(l.leafOf(Point3f(0.1f)), 0.5f), kBsdfFractions[0]);
    EXPECT_EQ(l.bsdfFraction(l.leafOf(Point3f(0.9f)), 0.5f), 1.0f);
    const uint32_t few = l.leafOf(Point3f(0.5f, 0.1f, 0.9f));
    if (few != l.leafOf(Point3f(0.1f)) && few != l.leafOf(Point3f(0.9f))) {
        EXPECT_EQ(l.bsdfFraction(few, 0.5f), 0.5f);
    }
}

// The moment ratio weighs the learnt fractions' second moments against the BSDF's alone,
// over the leaves that learn one; keepsGuide ends the training on it from kFirstJudged on, or
// at the last iteration of a shorter schedule.
TEST(SDTree, TheMomentRatioSaysWhetherTheGuidePays) {
    GuideParams params;
    auto s = GuideStats::next(Guide::first(), params);  // one leaf
    EXPECT_LT(s->momentRatio(), 0);                     // nothing learnt: no ratio
    // 300 vertices whose light came where the guide's density is 4 times the BSDF's: with
    // fraction 0.1, f^2/p / (0.1 + 0.9 * 4) per record, against 1 with the BSDF alone.
    for (int i = 0; i < 300; ++i) s->recordFraction(Point3f(0.5f), 1.0f, 1.0f, 4.0f);
    EXPECT_NEAR(s->momentRatio(), 1 / 3.7, 1e-3);
    GuideConfig c;          // minGain 0.3
    const size_t plan = 5;  // iterations of a long schedule
    EXPECT_TRUE(keepsGuide(c, kFirstJudged, plan, s->momentRatio()));
    auto poor = GuideStats::next(Guide::first(), params);
    for (int i = 0; i < 300; ++i) poor->recordFraction(Point3f(0.5f), 1.0f, 1.0f, 0.25f);
    EXPECT_DOUBLE_EQ(poor->momentRatio(), 1.0);  // the BSDF alone is best: nothing gained
    EXPECT_FALSE(keepsGuide(c, kFirstJudged, plan, poor->momentRatio()));
    EXPECT_FALSE(keepsGuide(c, plan - 1, plan, poor->momentRatio()));
    EXPECT_TRUE(keepsGuide(c, kFirstJudged - 1, plan, poor->momentRatio()));  // too early
    // A schedule too short to reach kFirstJudged is judged at its last iteration, but not at
    // its first, which rendered with no guide learnt.
    EXPECT_FALSE(keepsGuide(c, 1, 2, poor->momentRatio()));
    EXPECT_TRUE(keepsGuide(c, 1, 2, s->momentRatio()));
    EXPECT_TRUE(keepsGuide(c, 0, 2, poor->momentRatio()));
    EXPECT_TRUE(keepsGuide(c, 0, 1, poor->momentRatio()));
    c.minGain = 0;
    EXPECT_TRUE(keepsGuide(c, kFirstJudged, plan, poor->momentRatio()));  // always kept
    EXPECT_TRUE(keepsGuide(c, 1, 2, poor->momentRatio()));
    // A gain just below minGain does not pay; just above, it does.
    c.minGain = 0.73f;
    EXPECT_FALSE(keepsGuide(c, kFirstJudged, plan, s->momentRatio()));
    c.minGain = 0.72f;
    EXPECT_TRUE(keepsGuide(c, kFirstJudged, plan, s->momentRatio()));
}

// Values that are not finite or not positive are counted as records but add no energy.
TEST(SDTree, NonFiniteRecordsAddNothing) {
    GuideParams params;
    Guide g = Guide::first();
    auto s = GuideStats::next(g, params);
    s->record(Point3f(0.5f), Vector3f(0, 0, 1), std::nanf(""));
    s->record(Point3f(0.5f), Vector3f(0, 0, 1), -1.0f);
    s->record(Point3f(0.5f), Vector3f(0, 0, 1), std::numeric_limits<float>::infinity());
    Guide l = learn(*s, 1, params);
    EXPECT_EQ(s->records(0), 3u);
    // The infinite value is clamped: the guide learns its direction, finitely.
    uint32_t leaf = l.leafOf(Point3f(0.5f));
    ASSERT_TRUE(l.hasEnergy(leaf));
    EXPECT_TRUE(std::isfinite(l.pdf(leaf, Vector3f(0, 0, 1))));
    EXPECT_GT(l.pdf(leaf, Vector3f(0, 0, 1)), l.pdf(leaf, Vector3f(0, 0, -1)));
}

// The first guide's cube is the records' bounds with the margin; records at a single point
// give a cube of edge 1 around it; no records, no cube.
TEST(SDTree, TheFirstCubeComesFromTheRecords) {
    const GuideParams params;
    auto s = GuideStats::next(Guide::first(), params);
    EXPECT_FALSE(s->hasBounds());
    EXPECT_FALSE(learn(*s, 1, params).layout().hasCube());
    s->record(Point3f(1, -1, -0.0f), Vector3f(0, 0, 1), 1.0f);
    s->record(Point3f(3, -0.5f, 0), Vector3f(0, 0, 1), 1.0f);
    s->record(Point3f(2, 0, 0.5f), Vector3f(0, 0, 1), 1.0f);
    s->record(Point3f(NAN, 10, 10), Vector3f(0, 0, 1), 1.0f);  // counted, but no bounds
    EXPECT_EQ(s->records(0), 4u);
    EXPECT_EQ(s->boundsLo().x, 1.0f);
    EXPECT_EQ(s->boundsHi().y, 0.0f);
    EXPECT_FALSE(std::signbit(s->boundsLo().z));  // -0 is kept as +0
    const SDLayout L = learn(*s, 1, params).layout();
    EXPECT_FLOAT_EQ(L.size, 2 * 1.002f);
    EXPECT_FLOAT_EQ(L.origin.x, 1 - 0.002f);
    EXPECT_FLOAT_EQ(L.origin.y, -1 - 0.002f);
    auto point = GuideStats::next(Guide::first(), params);
    point->record(Point3f(5, 5, 5), Vector3f(0, 0, 1), 1.0f);
    EXPECT_FLOAT_EQ(learn(*point, 1, params).layout().size, 1.002f);
}

}  // namespace
}  // namespace tessera
