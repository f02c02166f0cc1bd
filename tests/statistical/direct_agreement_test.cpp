// direct_ems, direct_mats and direct_mis estimate the same quantity: on Tessera's Cornell box
// (diffuse spheres, one area light) their images must agree within their noise.
//
// Test: the box is rendered at 32 x 32 with a box filter, so pixel values are independent
// estimates. For each pair of integrators and each of 16 regions of 8 x 8 pixels, the
// per-pixel differences have expectation 0 whatever the pixel; a two-sided t-test on the 64
// differences (63 dof) of the channel mean. 3 pairs x 16 regions = 48 tests form a family at
// α = 0.01 (Bonferroni: each at 0.01/48). Fixed seeds, a different one per integrator.
#include <gtest/gtest.h>

#include "stats.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

constexpr int kRes = 32, kRegion = 8;

Image renderBox(const std::string& integrator, int spp, uint64_t seed) {
    std::string meshes;
    const char* albedo[] = {"0.73 0.71 0.68",
                            "0.73 0.71 0.68",
                            "0.73 0.71 0.68",
                            "0.63 0.065 0.05",
                            "0.12 0.45 0.15",
                            "0.8",
                            "0.8"};
    const char* names[] = {"floor", "ceiling", "back", "left", "right", "sphere1", "sphere2"};
    for (int i = 0; i < 7; ++i)
        meshes += fmt::format(
            "<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/{}.obj\"/>"
            "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"{}\"/></bsdf></mesh>\n",
            names[i], albedo[i]);
    std::string xml = fmt::format(
        "<scene>\n<integrator type=\"{}\"/>\n"
        "<camera type=\"perspective\"><float name=\"fov\" value=\"38\"/>"
        "<integer name=\"width\" value=\"{}\"/><integer name=\"height\" value=\"{}\"/>"
        "<transform name=\"toWorld\"><scale value=\"-1,1,1\"/>"
        "<lookat origin=\"0,1,3.7\" target=\"0,1,0\" up=\"0,1,0\"/></transform>"
        "<rfilter type=\"box\"/></camera>\n"
        "<sampler type=\"independent\"><integer name=\"sampleCount\" value=\"{}\"/></sampler>\n{}"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/light.obj\"/>"
        "<emitter type=\"area\"><color name=\"radiance\" value=\"18 18 18\"/></emitter></mesh>\n"
        "</scene>\n",
        integrator, kRes, kRes, spp, meshes);
    auto scene = std::static_pointer_cast<Scene>(
        loadSceneString(xml, "agree.xml", std::string(TESSERA_SCENES_DIR) + "/cbox"));
    LocalRenderOptions o;
    o.seed = seed;
    o.threads = 2;
    auto res = renderLocal(*scene, o);
    EXPECT_EQ(res.accumulator.invalidSamples(), 0u) << integrator;
    return res.accumulator.resolve();
}

double pixel(const Image& img, int x, int y) {
    const float* p = img.at(x, y);
    return (double(p[0]) + p[1] + p[2]) / 3;
}

struct Worst {
    double t = 0;
    int rx = 0, ry = 0;
};

// The largest |t| over the regions for the pixel-wise difference a - b.
Worst worstRegion(const Image& a, const Image& b) {
    Worst w;
    for (int ry = 0; ry < kRes / kRegion; ++ry)
        for (int rx = 0; rx < kRes / kRegion; ++rx) {
            std::vector<double> diff;
            for (int y = ry * kRegion; y < (ry + 1) * kRegion; ++y)
                for (int x = rx * kRegion; x < (rx + 1) * kRegion; ++x)
                    diff.push_back(pixel(a, x, y) - pixel(b, x, y));
            auto e = stats::meanOf(diff);
            double t = e.stdError > 0 ? e.mean / e.stdError : (e.mean == 0 ? 0 : 1e9);
            if (std::abs(t) > std::abs(w.t)) w = {t, rx, ry};
        }
    return w;
}

TEST(DirectAgreement, EmsMatsMisAgreeOnTheCornellBox) {
    Image ems = renderBox("direct_ems", 32, 101);
    Image mats = renderBox("direct_mats", 128, 202);
    Image mis = renderBox("direct_mis", 32, 303);
    const int tests = 3 * (kRes / kRegion) * (kRes / kRegion);
    const double lim = stats::tThreshold(0.01 / tests, kRegion * kRegion - 1);
    struct Pair {
        const char* name;
        const Image* a;
        const Image* b;
    } pairs[] = {
        {"ems - mats", &ems, &mats}, {"ems - mis", &ems, &mis}, {"mats - mis", &mats, &mis}};
    for (auto& p : pairs) {
        Worst w = worstRegion(*p.a, *p.b);
        EXPECT_LT(std::abs(w.t), lim)
            << p.name << ": region (" << w.rx << ", " << w.ry << ") differs, t = " << w.t;
    }
    // Not trivially black: the lit box has a clearly positive mean.
    double sum = 0;
    for (int y = 0; y < kRes; ++y)
        for (int x = 0; x < kRes; ++x) sum += pixel(mis, x, y);
    EXPECT_GT(sum / (kRes * kRes), 0.05);
}

// The comparison has power: an image darkened by 3% is told apart from the unbiased one.
TEST(DirectAgreement, DetectsABiasOfThreePercent) {
    Image ems = renderBox("direct_ems", 32, 101);
    Image mis = renderBox("direct_mis", 32, 303);
    for (float& v : mis.rgb) v *= 0.97f;
    const double lim = stats::tThreshold(0.01 / 48, kRegion * kRegion - 1);
    EXPECT_GT(std::abs(worstRegion(ems, mis).t), lim);
}

}  // namespace
}  // namespace tessera
