// path_guided estimates what path_mis estimates: the guide changes the density directions are
// drawn with, never the expectation. On Tessera's Cornell box with its mirror and glass spheres
// (caustics, where the guide matters) and in the furnace (where L = 1 / (1 - a) is known),
// their images must agree within their noise.
//
// Test: 32 x 32 with a box filter, so pixel values are independent estimates. For each of 16
// regions of 8 x 8 pixels, a two-sided t-test on the 64 per-pixel differences (63 dof) of the
// channel mean, at a family-wise alpha of 0.01 (Bonferroni over the regions of a scene). Fixed
// seeds, a different one per integrator.
#include <gtest/gtest.h>

#include "caustic_box.h"
#include "stats.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
// Named, not anonymous: the unity build puts this file beside direct_agreement_test.cpp.
namespace guided_agreement {

constexpr int kRes = 32, kRegion = 8, kRegions = (kRes / kRegion) * (kRes / kRegion);

std::string camera(const char* origin, const char* target) {
    return fmt::format(
        "<camera type=\"perspective\"><float name=\"fov\" value=\"38\"/>"
        "<integer name=\"width\" value=\"{}\"/><integer name=\"height\" value=\"{}\"/>"
        "<transform name=\"toWorld\"><lookat origin=\"{}\" target=\"{}\" up=\"0,1,0\"/>"
        "</transform><rfilter type=\"box\"/></camera>\n",
        kRes, kRes, origin, target);
}

// The Cornell box of scenes/cbox: a mirror sphere and a glass sphere.
std::string causticBox(const std::string& integrator) {
    const std::string meshes = testscenes::causticBoxMeshes();
    return fmt::format("<scene>\n{}{}{}</scene>\n", integrator, camera("0,1,3.7", "0,1,0"), meshes);
}

// Inside the furnace's cube (albedo 0.5, radiance 1): every pixel is 2.
std::string furnace(const std::string& integrator) {
    return fmt::format(
        "<scene>\n{}{}<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/cube.obj\"/>"
        "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.5\"/></bsdf>"
        "<emitter type=\"area\"><color name=\"radiance\" value=\"1\"/></emitter></mesh>\n"
        "</scene>\n",
        integrator, camera("0.1,0.05,0.2", "0,0,-1"));
}

Image render(const std::string& xml, const std::string& dir, uint64_t spp, uint64_t seed) {
    auto scene = std::static_pointer_cast<Scene>(
        loadSceneString(xml, "guided.xml", std::string(TESSERA_SCENES_DIR) + "/" + dir));
    LocalRenderOptions o;
    o.spp = spp;
    o.seed = seed;
    o.threads = 2;
    o.tileSize = 16;
    auto res = renderLocal(*scene, o);
    EXPECT_EQ(res.accumulator.invalidSamples(), 0u);
    return res.accumulator.resolve();
}

double pixel(const Image& img, int x, int y) {
    const float* p = img.at(x, y);
    return (double(p[0]) + p[1] + p[2]) / 3;
}

// The largest |t| over the regions for the pixel-wise difference a - b (b = nullptr: a - c).
double worstT(const Image& a, const Image* b, double c = 0) {
    double worst = 0;
    for (int ry = 0; ry < kRes / kRegion; ++ry)
        for (int rx = 0; rx < kRes / kRegion; ++rx) {
            std::vector<double> diff;
            for (int y = ry * kRegion; y < (ry + 1) * kRegion; ++y)
                for (int x = rx * kRegion; x < (rx + 1) * kRegion; ++x)
                    diff.push_back(pixel(a, x, y) - (b ? pixel(*b, x, y) : c));
            auto e = stats::meanOf(diff);
            double t = e.stdError > 0 ? e.mean / e.stdError : (e.mean == 0 ? 0 : 1e9);
            worst = std::max(worst, std::abs(t));
        }
    return worst;
}

const double kLimit = stats::tThreshold(0.01 / kRegions, kRegion* kRegion - 1);

// The guide trains on a quarter of the image's samples (1, 2, 4, ... 32 spp) and learns the
// caustics through the spheres; it is kept whatever it gains (minGain 0), so that the image's
// paths are guided.
const char* kGuided =
    "<integrator type=\"path_guided\"><float name=\"trainingBudget\" value=\"0.25\"/>"
    "<float name=\"minGain\" value=\"0\"/></integrator>";

TEST(GuidedAgreement, AgreesWithPathMisOnCaustics) {
    Image mis = render(causticBox("<integrator type=\"path_mis\"/>"), "cbox", 256, 11);
    Image guided = render(causticBox(kGuided), "cbox", 256, 12);
    EXPECT_LT(worstT(guided, &mis), kLimit);
    double sum = 0;
    for (float v : guided.rgb) sum += v;
    EXPECT_GT(sum / guided.rgb.size(), 0.05);  // not trivially black
}

TEST(GuidedAgreement, FurnaceIsOneOverOneMinusAlbedo) {
    Image guided = render(furnace(kGuided), "furnace", 256, 21);
    EXPECT_LT(worstT(guided, nullptr, 2.0), kLimit);
}

// The comparison has power: path_guided with its paths cut at three segments (no light after
// the second bounce) is told apart from path_mis.
TEST(GuidedAgreement, DetectsMissingLight) {
    Image mis = render(causticBox("<integrator type=\"path_mis\"/>"), "cbox", 256, 11);
    Image cut = render(causticBox("<integrator type=\"path_guided\"><integer name=\"maxDepth\" "
                                  "value=\"3\"/></integrator>"),
                       "cbox", 256, 14);
    EXPECT_GT(worstT(cut, &mis), kLimit);
}

}  // namespace guided_agreement
}  // namespace tessera
