// Target-error rendering (label `statistical`): on the project's Cornell box at 64x64
// (direct_mis, 16-pixel tiles, passes of 1 spp, seed 7) rendering each tile until its
// estimated relMSE is below E = 3e-3 must end with a true relMSE within 20% of E, measured
// against a 1536-spp reference of another seed (its own noise, from its halves, must be
// below 1% of E and is subtracted), and with fewer samples than a uniform render of the
// same seed needs for the same true error (the uniform curve is interpolated in log-log
// between its passes). Deterministic: fixed seeds, no timing.
#include <gtest/gtest.h>

#include "small_scene.h"
#include "tessera/convergence.h"

using namespace tessera;

TEST(TargetError, CornellBoxReachesTargetWithFewerSamples) {
    auto scene = testscenes::projectScene("cbox-diffuse.xml", "direct_mis", 64);
    testscenes::Reference ref = testscenes::renderReference(*scene, 1536);
    const double E = 3e-3;
    ASSERT_LT(ref.selfRelMSE, 0.01 * E) << "reference too noisy";

    AdaptiveRenderOptions o;
    o.targetError = E;
    o.maxSpp = 256;
    o.passSpp = 1;
    o.tileSize = 16;
    o.seed = 7;
    AdaptiveRenderResult r = renderAdaptive(*scene, o);
    EXPECT_TRUE(r.reachedTarget);
    double adaptiveTrue = compareImages(r.image.resolve(), ref.image).relmse - ref.selfRelMSE;
    double pixels = 64.0 * 64.0;

    // The uniform render's true error against its samples per pixel.
    AdaptiveRenderOptions u = o;
    u.targetError = 0;
    u.maxSpp = 48;
    std::vector<CurvePoint> curve;  // (spp, true relMSE)
    u.onPass = [&](size_t round, const job::JobImage& est, double) {
        curve.push_back(
            {double(round + 1), compareImages(est.resolve(), ref.image).relmse - ref.selfRelMSE});
    };
    renderAdaptive(*scene, u);
    auto uniformSpp = timeToError(curve, adaptiveTrue);
    ASSERT_TRUE(uniformSpp) << "uniform render did not reach " << adaptiveTrue << " by 48 spp";
    double uniformSamples = *uniformSpp * pixels;
    std::printf(
        "target %.3g: adaptive true relMSE %.4g (estimated %.4g) with %.0f samples "
        "(%.2f spp mean); uniform needs %.2f spp = %.0f samples for that error: "
        "%.1f%% fewer\n",
        E, adaptiveTrue, r.image.estimatedRelMSE(), double(r.totalSamples),
        double(r.totalSamples) / pixels, *uniformSpp, uniformSamples,
        100.0 * (1.0 - double(r.totalSamples) / uniformSamples));
    EXPECT_NEAR(adaptiveTrue / E, 1.0, 0.2);
    EXPECT_LT(double(r.totalSamples), uniformSamples);
}

// The same on the glass sphere (cbox.xml, path_mis), whose caustic paths are rare bright
// samples: an estimate from a few of them is too low, and a stop on it would end far above
// the target. The stop must end with a true relMSE at most 1.33x the target, with either
// sampler (passes of 8 spp; the sobol sampler's replicates of 32 samples are its independent
// groups). The reference (4096 spp, another seed) has its own noise subtracted.
TEST(TargetError, GlassSphereStopsAtMostAThirdAboveTarget) {
    auto refScene = testscenes::projectScene("cbox.xml", "path_mis", 64);
    testscenes::Reference ref = testscenes::renderReference(*refScene, 4096);
    const double E = 0.01;
    ASSERT_LT(ref.selfRelMSE, 0.1 * E) << "reference too noisy";
    for (const char* sampler : {"independent", "sobol"}) {
        auto scene = testscenes::projectScene("cbox.xml", "path_mis", 64, sampler);
        AdaptiveRenderOptions o;
        o.targetError = E;
        o.maxSpp = 2048;
        o.passSpp = 8;
        o.tileSize = 16;
        o.seed = 7;
        AdaptiveRenderResult r = renderAdaptive(*scene, o);
        double truth = compareImages(r.image.resolve(), ref.image).relmse - ref.selfRelMSE;
        std::printf("%s: target %.3g, true relMSE %.4g (estimated %.4g, %s) with %.1f spp mean\n",
                    sampler, E, truth, r.image.estimatedRelMSE(),
                    r.image.reliable() ? "reliable" : "not reliable",
                    double(r.totalSamples) / (64.0 * 64.0));
        EXPECT_TRUE(r.reachedTarget) << sampler;
        EXPECT_LE(truth, 1.33 * E) << sampler;
    }
}
