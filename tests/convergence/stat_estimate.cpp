// Statistical validation of the live error estimate (label `statistical`).
//
// On the project's Cornell boxes at 64x64, rendered tile by tile (16-pixel tiles, so that the
// tile-wise feeding the farm uses is what is tested) in passes of 1 spp, the estimated relMSE
// after 4, 6 and 8 passes must lie within ±25% of the true relMSE against a 1024- or 1536-spp
// reference of an independent seed. The true relMSE measured against a reference contains the
// reference's own noise; it is subtracted (it must be below 1% of the error compared,
// checked from the reference's two halves). The seed is fixed (7), which makes the test
// deterministic, but note what one render can promise: across seeds 1-8 (direct_mis, same
// set-up) the estimate/true ratio ranged 0.71-1.20 after 4 passes and 0.80-1.26 after 8
// (standard deviation ~0.15, mean ~1.04): rare bright samples move both the true error of
// one render and its estimate. So ±25% on a single 64x64 render is not a 5-sigma bound; the
// test catches biases larger than that (e.g. dropping the P-1 correction, the plain-merge
// edge bias, an unlimited denominator correction: 40x), not every bad seed. See
// docs/convergence.md.
#include <gtest/gtest.h>

#include "small_scene.h"

using namespace tessera;
using namespace testscenes;

namespace {

void checkEstimate(const std::string& file, const std::string& integrator, uint64_t refSpp) {
    auto scene = projectScene(file, integrator, 64);
    Reference ref = renderReference(*scene, refSpp);
    AdaptiveRenderOptions o;
    o.maxSpp = 8;
    o.passSpp = 1;
    o.tileSize = 16;
    o.seed = 7;
    std::vector<std::pair<double, double>> pairs;  // (estimated, true) after 4, 6, 8 passes
    o.onPass = [&](size_t round, const job::JobImage& est, double) {
        size_t passes = round + 1;
        if (passes < 4 || passes % 2) return;
        double truth = compareImages(est.resolve(), ref.image).relmse - ref.selfRelMSE;
        pairs.push_back({est.estimatedRelMSE(), truth});
    };
    renderAdaptive(*scene, o);
    ASSERT_EQ(pairs.size(), 3u);
    for (size_t i = 0; i < pairs.size(); ++i) {
        auto [est, truth] = pairs[i];
        SCOPED_TRACE(::testing::Message()
                     << integrator << " on " << file << ", " << 4 + 2 * i << " passes: estimated "
                     << est << ", true " << truth << ", reference self-relMSE " << ref.selfRelMSE);
        EXPECT_LT(ref.selfRelMSE, 0.01 * truth) << "reference too noisy";
        EXPECT_NEAR(est / truth, 1.0, 0.25);
        std::printf("%s %s passes=%zu est=%.5g true=%.5g ratio=%.3f refself=%.3g\n", file.c_str(),
                    integrator.c_str(), 4 + 2 * i, est, truth, est / truth, ref.selfRelMSE);
    }
}

}  // namespace

TEST(ErrorEstimate, DirectMisCornellBox) { checkEstimate("cbox-diffuse.xml", "direct_mis", 1536); }
TEST(ErrorEstimate, DirectEmsCornellBox) { checkEstimate("cbox-diffuse.xml", "direct_ems", 1536); }
TEST(ErrorEstimate, PathMisDiffuseCornellBox) {
    checkEstimate("cbox-diffuse.xml", "path_mis", 1024);
}
// cbox.xml (glass sphere, caustic fireflies) is tested with passes of 8 spp in stat_heavy.cpp.
