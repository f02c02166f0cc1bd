// Split invariance: the image does not depend on how it is cut into tiles and passes, nor on
// how many threads render it (the sampler is a pure function of the sample's identity).
#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>

#include "hit_agreement.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

// Tessera's Cornell box meshes at 64 x 64, with a filter whose border spans two pixels.
std::shared_ptr<Scene> smallBox(const std::string& integrator, const std::string& filter,
                                const ParseOptions& po = {}) {
    // "gaussian_importance": the Gaussian, importance sampled.
    const size_t cut = filter.find('_');
    const std::string type = filter.substr(0, cut);
    const std::string importance =
        cut == std::string::npos ? "" : "<boolean name=\"importance\" value=\"true\"/>";
    std::string meshes;
    for (const char* m : {"floor", "ceiling", "back", "left", "right", "sphere1", "sphere2"})
        meshes += std::string("<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/") + m +
                  ".obj\"/><bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.6 0.5 "
                  "0.4\"/></bsdf></mesh>\n";
    // path_guided keeps its guide whatever it gains, so that its guided paths are compared.
    const std::string keep =
        integrator == "path_guided" ? "<float name=\"minGain\" value=\"0\"/>" : "";
    std::string xml =
        "<scene>\n<integrator type=\"" + integrator + "\">" + keep +
        "</integrator>\n"
        "<camera type=\"perspective\"><float name=\"fov\" value=\"38\"/>"
        "<integer name=\"width\" value=\"64\"/><integer name=\"height\" value=\"64\"/>"
        "<transform name=\"toWorld\">"
        "<lookat origin=\"0,1,3.7\" target=\"0,1,0\" up=\"0,1,0\"/></transform>"
        "<rfilter type=\"" +
        type + "\">" + importance +
        "</rfilter></camera>\n"
        "<sampler type=\"independent\"><integer name=\"sampleCount\" value=\"8\"/></sampler>\n" +
        meshes +
        "<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/light.obj\"/>"
        "<emitter type=\"area\"><color name=\"radiance\" value=\"18 18 18\"/></emitter></mesh>\n"
        "</scene>\n";
    return std::static_pointer_cast<Scene>(
        loadSceneString(xml, "split.xml", std::string(TESSERA_SCENES_DIR) + "/cbox", po));
}

Image render(const Scene& scene, int tileSize, uint64_t passSpp, int threads, uint64_t seed = 5) {
    LocalRenderOptions o;
    o.tileSize = tileSize;
    o.passSpp = passSpp;
    o.threads = threads;
    o.seed = seed;
    return renderLocal(scene, o).accumulator.resolve();
}

// Relative per-pixel agreement; returns the number of values that differ by more. Relative to
// at least 1e-2 of the image's scale: a pixel whose signed samples (Mitchell, importance
// sampled) nearly cancel keeps only the rounding of the summation order, which threads vary.
size_t countDisagreeing(const Image& a, const Image& b, double rel) {
    size_t bad = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i) {
        double x = a.rgb[i], y = b.rgb[i];
        if (std::abs(x - y) > rel * std::max({std::abs(x), std::abs(y), 1e-2})) ++bad;
    }
    return bad;
}

class SplitInvariance : public ::testing::TestWithParam<std::tuple<const char*, const char*>> {};

TEST_P(SplitInvariance, OneTileOnePassEqualsSixteenTilesFourPasses) {
    auto [integrator, filter] = GetParam();
    auto scene = smallBox(integrator, filter);
    Image whole = render(*scene, 64, 8, 1);  // 1 tile x 1 pass
    Image split = render(*scene, 16, 2, 2);  // 16 tiles x 4 passes, 2 threads
    ASSERT_EQ(whole.rgb.size(), split.rgb.size());
    EXPECT_EQ(countDisagreeing(whole, split, 1e-5), 0u);
    // The image is not trivially black (the test could not fail otherwise).
    double sum = 0;
    for (float v : whole.rgb) sum += v;
    EXPECT_GT(sum / whole.rgb.size(), 0.01);
    // And a different seed does change it: the comparison is sensitive.
    Image other = render(*scene, 64, 8, 1, 6);
    EXPECT_GT(countDisagreeing(whole, other, 1e-5), whole.rgb.size() / 10);
}

INSTANTIATE_TEST_SUITE_P(, SplitInvariance,
                         ::testing::Values(std::make_tuple("direct_mis", "gaussian"),
                                           std::make_tuple("direct_ems", "mitchell"),
                                           std::make_tuple("ao", "tent"),
                                           std::make_tuple("direct_mats", "box"),
                                           std::make_tuple("direct_mis", "gaussian_importance"),
                                           std::make_tuple("path_mis", "mitchell_importance"),
                                           // Its training too runs split and threaded.
                                           std::make_tuple("path_guided", "gaussian")),
                         [](const auto& info) {
                             return std::string(std::get<0>(info.param)) + "_" +
                                    std::get<1>(info.param);
                         });

// The compact BVH (--compact-bvh) is another layout of the same robust BVH. Embree does not
// promise the same bits from another layout (a ray on a shared edge may find the other
// triangle, t may round differently), and a path tracer amplifies such a difference into a
// different path: so the hits agree within the bounds of hit_agreement.h, and the images
// agree within a small fraction of their Monte Carlo noise, not pixel for pixel.
test::PrimaryHit traceAccel(const Scene& scene, const Ray3f& ray) {
    test::PrimaryHit h;
    Intersection its;
    if (!scene.accel().intersect(ray, its)) return h;
    h.hit = true;
    const auto& meshes = scene.meshes();
    h.geom = uint32_t(std::find_if(meshes.begin(), meshes.end(),
                                   [&](const auto& m) { return m.get() == its.mesh; }) -
                      meshes.begin());
    h.prim = its.primIndex;
    h.t = its.t;
    h.u = its.p.x;  // the hit point stands in for the barycentrics in the bit comparison
    h.v = its.p.y;
    return h;
}

TEST(BvhLayout, CompactAgreesWithFast) {
    ParseOptions po;
    po.compactBvh = true;
    auto compact = smallBox("path_mis", "gaussian", po);
    auto fast = smallBox("path_mis", "gaussian");
    EXPECT_TRUE(rtcGetSceneFlags(compact->accel().handle()) & RTC_SCENE_FLAG_COMPACT);
    EXPECT_FALSE(rtcGetSceneFlags(fast->accel().handle()) & RTC_SCENE_FLAG_COMPACT);
    EXPECT_TRUE(rtcGetSceneFlags(compact->accel().handle()) & RTC_SCENE_FLAG_ROBUST);

    // Primary rays, 16 per pixel.
    auto hits = [](const Scene& s) {
        return test::primaryHits(*s.camera(), 4, [&](const Ray3f& r) { return traceAccel(s, r); });
    };
    test::HitAgreement h = test::compareHits(hits(*compact), hits(*fast));
    std::cout << "compact vs fast primary hits: " << h.summary() << "\n";
    EXPECT_GT(h.bothHit, h.rays / 2) << h.summary();  // the rays see the box
    EXPECT_LE(h.hitMissDiffer, h.rays / 1000) << h.summary();
    EXPECT_LE(h.primDiffer, h.rays / 1000) << h.summary();
    EXPECT_LE(h.maxRelT, 1e-5) << h.summary();

    // The images: the layouts' difference is a small part of the noise between two seeds.
    Image a = render(*compact, 16, 4, 2), b = render(*fast, 16, 4, 2);
    Image other = render(*fast, 16, 4, 2, 6);
    ImageDiff layout = compareImages(a, b), noise = compareImages(other, b);
    std::cout << "compact vs fast image: relMSE " << layout.relmse << ", " << layout.differingPixels
              << " of " << layout.pixels << " pixels differ; another seed: relMSE " << noise.relmse
              << "\n";
    EXPECT_GT(noise.relmse, 0);
    EXPECT_LT(layout.relmse, 0.05 * noise.relmse);
}

}  // namespace
}  // namespace tessera
