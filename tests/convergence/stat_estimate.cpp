// Statistical validation of the live error estimate (label `statistical`).
//
// On the project's Cornell boxes at 64x64, rendered tile by tile (16-pixel tiles, so that the
// tile-wise feeding the farm uses is what is tested) in passes of 1 spp, the estimated relMSE
// after 4, 6 and 8 passes must lie within ±25% of the true relMSE against a 1024- or 1536-spp reference
// of an independent seed. The true relMSE measured against a reference contains the
// reference's own noise; it is subtracted (it must be below 1% of the error compared,
// checked from the reference's two halves). Seeds are fixed. The estimate averages 4096
// pixels x 3 channels with 3-7 degrees of freedom each, so its own noise is a few per cent;
// the ratios measured (docs/convergence.md: 0.89-1.13) are the estimator's small-pass-count
// bias, and ±25% leaves a margin of more than 3 standard deviations of that noise (a
// failure means a real bias, not bad luck).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "render/adaptive.h"
#include "scene/parser.h"
#include "scene/scene.h"
#include "tessera/image.h"

using namespace tessera;

namespace {

std::string readText(const std::string& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// The project scene at a small resolution.
std::shared_ptr<Scene> smallScene(const std::string& file, const std::string& integrator,
                                  int size) {
    std::string dir = std::string(TESSERA_SCENES_DIR) + "/cbox";
    std::string xml = readText(dir + "/" + file);
    if (xml.empty()) throw std::runtime_error("cannot read " + dir + "/" + file);
    for (const char* k : {"width", "height"}) {
        std::string from = std::string("name=\"") + k + "\" value=\"256\"";
        auto pos = xml.find(from);
        if (pos == std::string::npos) throw std::runtime_error(std::string("no 256 ") + k);
        xml.replace(pos, from.size(),
                    std::string("name=\"") + k + "\" value=\"" + std::to_string(size) + "\"");
    }
    ParseOptions po;
    po.integratorOverride = integrator;
    auto obj = loadSceneString(xml, file, dir, po);
    return std::static_pointer_cast<Scene>(obj);
}

struct Reference {
    Image image;
    double selfRelMSE = 0;
};

Reference renderReference(const Scene& scene, uint64_t spp) {
    AdaptiveRenderOptions o;
    o.maxSpp = spp;
    o.passSpp = spp / 8;
    o.tileSize = 32;
    o.seed = 1000003;  // independent of the renders compared with it
    Accumulator half;
    o.onPass = [&](size_t round, const ErrorEstimator& est, double) {
        if (round == 3) half = est.accumulator();
    };
    AdaptiveRenderResult r = renderAdaptive(scene, o);
    Reference ref;
    ref.image = r.estimator.resolve();
    Accumulator second = r.estimator.accumulator();
    for (size_t i = 0; i < second.sums().size(); ++i) second.sums()[i] -= half.sums()[i];
    // Two equal halves: relMSE(h0, h1) estimates 4x the full reference's own relMSE.
    ref.selfRelMSE = compareImages(half.resolve(), second.resolve()).relmse / 4;
    return ref;
}

void checkEstimate(const std::string& file, const std::string& integrator, uint64_t refSpp) {
    auto scene = smallScene(file, integrator, 64);
    Reference ref = renderReference(*scene, refSpp);
    AdaptiveRenderOptions o;
    o.maxSpp = 8;
    o.passSpp = 1;
    o.tileSize = 16;
    o.seed = 7;
    std::vector<std::pair<double, double>> pairs;  // (estimated, true) after 4, 6, 8 passes
    o.onPass = [&](size_t round, const ErrorEstimator& est, double) {
        size_t passes = round + 1;
        if (passes < 4 || passes % 2) return;
        double truth = compareImages(est.resolve(), ref.image).relmse - ref.selfRelMSE;
        pairs.push_back({est.estimatedRelMSE(), truth});
    };
    renderAdaptive(*scene, o);
    ASSERT_EQ(pairs.size(), 3u);
    for (size_t i = 0; i < pairs.size(); ++i) {
        auto [est, truth] = pairs[i];
        SCOPED_TRACE(::testing::Message() << integrator << " on " << file << ", "
                                          << 4 + 2 * i << " passes: estimated " << est
                                          << ", true " << truth << ", reference self-relMSE "
                                          << ref.selfRelMSE);
        EXPECT_LT(ref.selfRelMSE, 0.01 * truth) << "reference too noisy";
        EXPECT_NEAR(est / truth, 1.0, 0.25);
        std::printf("%s %s passes=%zu est=%.5g true=%.5g ratio=%.3f refself=%.3g\n",
                    file.c_str(), integrator.c_str(), 4 + 2 * i, est, truth, est / truth,
                    ref.selfRelMSE);
    }
}

}  // namespace

TEST(ErrorEstimate, DirectMisCornellBox) { checkEstimate("cbox-diffuse.xml", "direct_mis", 1536); }
TEST(ErrorEstimate, DirectEmsCornellBox) { checkEstimate("cbox-diffuse.xml", "direct_ems", 1536); }
TEST(ErrorEstimate, PathMisDiffuseCornellBox) { checkEstimate("cbox-diffuse.xml", "path_mis", 1024); }
// Not cbox.xml: its glass sphere makes caustic fireflies, which the estimate misses (see
// docs/convergence.md, limits).
