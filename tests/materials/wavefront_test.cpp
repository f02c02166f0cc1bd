// The wavefront renderer against the scalar path loop it replaces (label `statistical`).
//
// Both draw the same sample dimensions for a path (integrators/path_dimensions.h), so with
// one seed they compute the same paths: images agree per pixel up to the float rounding of
// packet against single-ray traversal, which can flip a rare hit on an edge. Batch capacity
// must not change anything but the order of the sums.
#include "tessera/render/render/wavefront.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "project_scene.h"
#include "tessera/image.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/integrators/path_tracer.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

std::shared_ptr<Scene> cbox(const std::string& integrator, int size = 48) {
    return testscenes::projectScene("cbox.xml", integrator, size);
}

Image renderWith(const Scene& scene, RenderCore core, uint64_t spp, uint64_t seed) {
    LocalRenderOptions o;
    o.spp = spp;
    o.seed = seed;
    o.threads = 2;
    o.core = core;
    return renderLocal(scene, o).accumulator.resolve();
}

struct Agreement {
    size_t differing = 0;  // values differing by more than 1e-4 relative
    double relMse = 0;     // of a against b
};

Agreement agreement(const Image& a, const Image& b) {
    Agreement r;
    for (size_t i = 0; i < a.rgb.size(); ++i) {
        double x = a.rgb[i], y = b.rgb[i];
        if (std::abs(x - y) > 1e-4 * std::max({std::abs(x), std::abs(y), 1e-3})) ++r.differing;
        r.relMse += (x - y) * (x - y) / (y * y + 1e-2);
    }
    r.relMse /= double(a.rgb.size());
    return r;
}

class WavefrontAgainstScalar : public ::testing::TestWithParam<const char*> {};

TEST_P(WavefrontAgainstScalar, SamePathsSameImage) {
    auto scene = cbox(GetParam());
    ASSERT_NE(scene->integrator()->pathTracer(), nullptr);
    Image w = renderWith(*scene, RenderCore::Wavefront, 8, 3);
    Image s = renderWith(*scene, RenderCore::Scalar, 8, 3);
    Agreement a = agreement(w, s);
    std::printf("%s: %zu of %zu values differ, relMSE %.3g\n", GetParam(), a.differing,
                w.rgb.size(), a.relMse);
    // A few paths may take another turn at an edge; a different estimator would differ in
    // nearly every pixel.
    EXPECT_LE(a.differing, w.rgb.size() / 200) << GetParam();
    EXPECT_LT(a.relMse, 1e-4) << GetParam();
    // The check can fail: another seed makes other paths.
    Image other = renderWith(*scene, RenderCore::Scalar, 8, 4);
    EXPECT_GT(agreement(w, other).differing, w.rgb.size() / 2) << GetParam();
}

INSTANTIATE_TEST_SUITE_P(Strategies, WavefrontAgainstScalar,
                         ::testing::Values("path_mats", "path_ems", "path_mis", "direct_mats",
                                           "direct_ems", "direct_mis", "path_guided"));

// Depth-limited paths in an open box under a light at infinity and an area light: last
// segments that meet no emitter skip their closest-hit query (geometry/emitter_triangles.h),
// and under the sky an any-hit query decides whether they leave the scene. The images must
// still be the scalar loop's, which traces every segment.
std::shared_ptr<Scene> openBoxUnderSky(const std::string& integrator, int maxDepth) {
    const std::string depth =
        maxDepth > 0 ? "<integer name=\"maxDepth\" value=\"" + std::to_string(maxDepth) + "\"/>"
                     : "";
    const std::string head =
        "<scene>\n  <integrator type=\"" + integrator + "\">" + depth + "</integrator>\n";
    const std::string xml = head + R"(
  <camera type="perspective"><float name="fov" value="38"/>
    <integer name="width" value="48"/><integer name="height" value="48"/>
    <transform name="toWorld"><lookat origin="0, 1, 3.7" target="0, 1, 0" up="0, 1, 0"/></transform>
  </camera>
  <sampler type="independent"><integer name="sampleCount" value="8"/></sampler>
  <mesh type="obj"><string name="filename" value="meshes/floor.obj"/><bsdf type="diffuse"/></mesh>
  <mesh type="obj"><string name="filename" value="meshes/back.obj"/><bsdf type="diffuse"/></mesh>
  <mesh type="obj"><string name="filename" value="meshes/left.obj"/><bsdf type="diffuse"/></mesh>
  <mesh type="obj"><string name="filename" value="meshes/sphere1.obj"/><bsdf type="mirror"/></mesh>
  <mesh type="obj"><string name="filename" value="meshes/light.obj"/><bsdf type="diffuse"/>
    <emitter type="area"><color name="radiance" value="10 10 10"/></emitter></mesh>
  <emitter type="distantdisk"><float name="thetaA" value="40"/><color name="radiance" value="2 2 2"/>
    <transform name="toWorld"><lookat origin="0, 0, 0" target="-0.4, 1, 0.3" up="0, 0, 1"/></transform>
  </emitter>
</scene>)";
    return std::dynamic_pointer_cast<Scene>(
        loadSceneString(xml, "open-box.xml", std::string(TESSERA_SCENES_DIR) + "/cbox"));
}

TEST(Wavefront, LastSegmentsUnderASkySameImage) {
    for (auto [integrator, depth] : {std::pair{"direct_mis", 0},
                                     {"direct_mats", 0},
                                     {"path_mis", 2},
                                     {"path_mis", 3},
                                     {"path_mats", 3}}) {
        auto scene = openBoxUnderSky(integrator, depth);
        ASSERT_NE(scene, nullptr);
        Image w = renderWith(*scene, RenderCore::Wavefront, 8, 3);
        Image s = renderWith(*scene, RenderCore::Scalar, 8, 3);
        Agreement a = agreement(w, s);
        std::printf("%s, maxDepth %d: %zu of %zu values differ, relMSE %.3g\n", integrator, depth,
                    a.differing, w.rgb.size(), a.relMse);
        EXPECT_LE(a.differing, w.rgb.size() / 200) << integrator << " " << depth;
        EXPECT_LT(a.relMse, 1e-4) << integrator << " " << depth;
    }
}

// Capacities from a handful of paths (constant refill, packets mostly partial) to more paths
// than the tile has samples.
TEST(Wavefront, BatchCapacityChangesNothingButSummationOrder) {
    auto scene = cbox("path_mis", 32);
    const Camera& cam = *scene->camera();
    const PathTracer& pt = *scene->integrator()->pathTracer();
    auto sampler = scene->sampler()->clone();
    Rect tile{0, 0, 32, 32};
    std::vector<Image> images;
    for (uint32_t cap : {16u, 100u, 4096u}) {
        PathBatch batch(cap);
        WeightedTile t;
        t.allocate(tile, cam.filter()->borderSize(), cam.width(), cam.height());
        uint64_t invalid = 0;
        renderRowsWavefront(*scene, pt, tile, 0, 32, SampleRange{0, 4}, 9, *sampler, t, invalid,
                            batch);
        Accumulator acc;
        acc.reset(cam.width(), cam.height());
        acc.add(t);
        images.push_back(acc.resolve());
        EXPECT_EQ(invalid, 0u);
    }
    for (size_t k = 1; k < images.size(); ++k)
        for (size_t i = 0; i < images[0].rgb.size(); ++i)
            ASSERT_NEAR(images[k].rgb[i], images[0].rgb[i],
                        1e-5 * std::max(1.0f, std::abs(images[0].rgb[i])))
                << "capacity variant " << k << ", value " << i;
}

// A thread's path state is bounded by the batch capacity alone: linear in it, and the same
// before and after rendering more samples than the batch holds.
TEST(Wavefront, MemoryIsFixedByCapacity) {
    PathBatch small(64), large(1024);
    EXPECT_GT(small.memoryBytes(), 0u);
    EXPECT_EQ(large.memoryBytes(), 16 * small.memoryBytes());
    auto scene = cbox("path_mis", 24);
    const Camera& cam = *scene->camera();
    auto sampler = scene->sampler()->clone();
    Rect tile{0, 0, 24, 24};
    WeightedTile t;
    t.allocate(tile, cam.filter()->borderSize(), cam.width(), cam.height());
    uint64_t invalid = 0;
    const size_t before = small.memoryBytes();
    renderRowsWavefront(*scene, *scene->integrator()->pathTracer(), tile, 0, 24, SampleRange{0, 4},
                        1, *sampler, t, invalid, small);
    EXPECT_EQ(small.memoryBytes(), before);
}

}  // namespace
}  // namespace tessera
