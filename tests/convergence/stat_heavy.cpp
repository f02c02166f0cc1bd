// The live estimate on heavy tails (label `statistical`): the project's Cornell boxes at
// 64x64, 16-pixel tiles, passes of 8 spp up to 32 passes, three seeds, with the independent
// and the sobol sampler. After every pass from the 8th on, the estimate must either say it
// is not reliable (job::JobImage::reliable) or lie within [0.5, 2] of the true relMSE, and
// the mean over the seeds of the reliable ones within [0.75, 1.33], the true relMSE being
// against a sobol 4096-spp reference of another seed (whose own noise, from its halves, is
// subtracted). On the glass sphere (cbox.xml, path_mis) caustic paths are rare
// bright samples, on which an estimate from a pixel's own mean falls short. Deterministic:
// fixed seeds, no timing. See docs/convergence.md.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <vector>

#include "small_scene.h"

using namespace tessera;
using namespace testscenes;

namespace {

struct HeavyCase {
    const char* file;
    const char* integrator;
};

class HeavyTails : public ::testing::TestWithParam<HeavyCase> {};

TEST_P(HeavyTails, EstimateIsWithinBoundsOrSaysItIsNot) {
    const HeavyCase c = GetParam();
    // A sobol reference: at equal samples its own noise is a fraction of an independent one's,
    // which matters where sobol renders reach low errors (its passes of 512 samples are whole
    // replicates, so its halves are independent).
    auto refScene = projectScene(c.file, c.integrator, 64, "sobol");
    Reference ref = renderReference(*refScene, 4096);
    for (const char* sampler : {"independent", "sobol"}) {
        auto scene = projectScene(c.file, c.integrator, 64, sampler);
        std::map<size_t, std::vector<double>> ratios;  // reliable estimate / truth, by passes
        for (uint64_t seed : {1, 2, 3}) {
            AdaptiveRenderOptions o;
            o.maxSpp = 256;
            o.passSpp = 8;
            o.tileSize = 16;
            o.seed = seed;
            size_t reliableFrom = 0;
            o.onPass = [&](size_t round, const job::JobImage& est, double) {
                const size_t passes = round + 1;
                if (passes < 8) return;
                const double truth =
                    compareImages(est.resolve(), ref.image).relmse - ref.selfRelMSE;
                const double e = est.estimatedRelMSE();
                const bool ok = est.reliable();
                auto [a, b] = est.halfRelMSE(Rect{0, 0, est.width(), est.height()});
                std::printf(
                    "%s %s %s seed=%llu passes=%zu est=%.4g true=%.4g ratio=%.3f halves=%.4g/%.4g "
                    "reliable=%d refself=%.3g\n",
                    c.file, c.integrator, sampler, (unsigned long long)seed, passes, e, truth,
                    e / truth, a, b, int(ok), ref.selfRelMSE);
                EXPECT_LT(ref.selfRelMSE, 0.25 * truth) << "reference too noisy";
                if (!ok) return;
                if (!reliableFrom) reliableFrom = passes;
                EXPECT_GE(e / truth, 0.5)
                    << sampler << " seed " << seed << ", " << passes << " passes";
                EXPECT_LE(e / truth, 2.0)
                    << sampler << " seed " << seed << ", " << passes << " passes";
                ratios[passes].push_back(e / truth);
            };
            renderAdaptive(*scene, o);
            std::printf("%s %s %s seed=%llu reliable from pass %zu\n", c.file, c.integrator,
                        sampler, (unsigned long long)seed, reliableFrom);
        }
        // One render's true error is itself a noisy figure: the seeds' mean at each pass
        // count is held to the tighter bound.
        for (const auto& [passes, r] : ratios) {
            double mean = 0;
            for (double x : r) mean += x / double(r.size());
            EXPECT_GE(mean, 0.75) << sampler << ", " << passes << " passes";
            EXPECT_LE(mean, 1.33) << sampler << ", " << passes << " passes";
        }
    }
}

INSTANTIATE_TEST_SUITE_P(, HeavyTails,
                         ::testing::Values(HeavyCase{"cbox.xml", "path_mis"},
                                           HeavyCase{"cbox-diffuse.xml", "direct_mis"},
                                           HeavyCase{"cbox-diffuse.xml", "path_mis"}),
                         [](const auto& info) {
                             std::string f = info.param.file;
                             return std::string(f == "cbox.xml" ? "GlassSphere_" : "Diffuse_") +
                                    info.param.integrator;
                         });

}  // namespace
