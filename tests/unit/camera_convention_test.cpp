// The perspective camera's film orientation, worked out by hand from the definition of each
// convention rather than through any converter or second renderer.
//
// Camera at the origin, lookat target (0, 0, 1), up (0, 1, 0): camera +x is up x dir =
// (1, 0, 0), camera +y is world +y. fov 90 (tan(fov/2) = 1), 100 x 50 pixels (aspect 2).
// A small emitting square centred at world (1, 0.5, 5) is at x/z = 0.2, y/z = 0.1:
//   nori:     u = (1 - 0.2) / 2 = 0.4  -> pixel column 40 (left of centre)
//   nori2015: u = (1 + 0.2) / 2 = 0.6  -> pixel column 60 (right of centre)
//   both:     v = (1 - 0.1 * aspect / tan(fov/2)) / 2 = 0.4 -> pixel row 20 (above centre)
#include <gtest/gtest.h>

#include "render/render.h"
#include "scene/parser.h"
#include "scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

struct Centroid {
    double x = 0, y = 0;
    double weight = 0;
};

Centroid brightCentroid(const Image& img) {
    Centroid c;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            double v = img.rgb[3 * (size_t(y) * img.width + x)];
            if (v <= 0) continue;
            // Pixel centres sit at integer + 0.5.
            c.x += v * (x + 0.5);
            c.y += v * (y + 0.5);
            c.weight += v;
        }
    if (c.weight > 0) {
        c.x /= c.weight;
        c.y /= c.weight;
    }
    return c;
}

Centroid renderSquare(CameraConvention convention) {
    testing::ScratchDir dir;
    // Wound so that the geometric normal faces the camera (-z): the area light is one-sided.
    dir.write("square.obj",
              "v 0.9 0.4 5\nv 1.1 0.4 5\nv 1.1 0.6 5\nv 0.9 0.6 5\nf 1 3 2\nf 1 4 3\n");
    std::string xml = R"(<scene>
  <integrator type="direct"/>
  <camera type="perspective">
    <float name="fov" value="90"/>
    <integer name="width" value="100"/>
    <integer name="height" value="50"/>
    <transform name="toWorld"><lookat origin="0,0,0" target="0,0,1" up="0,1,0"/></transform>
    <rfilter type="box"/>
  </camera>
  <sampler type="independent"><integer name="sampleCount" value="16"/></sampler>
  <mesh type="obj">
    <string name="filename" value="square.obj"/>
    <emitter type="area"><color name="radiance" value="1 1 1"/></emitter>
  </mesh>
</scene>)";
    ParseOptions po;
    po.cameraConvention = convention;
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "square.xml", dir.path(), po));
    LocalRenderOptions o;
    o.threads = 1;
    return brightCentroid(renderLocal(*scene, o).accumulator.resolve());
}

TEST(CameraConvention, NoriPutsCameraPlusXOnTheLeft) {
    Centroid c = renderSquare(CameraConvention::Nori);
    ASSERT_GT(c.weight, 0) << "the square is not in the image at all";
    EXPECT_NEAR(c.x, 40.0, 0.25);
    EXPECT_NEAR(c.y, 20.0, 0.25);
}

TEST(CameraConvention, Nori2015PutsCameraPlusXOnTheRight) {
    Centroid c = renderSquare(CameraConvention::Nori2015);
    ASSERT_GT(c.weight, 0) << "the square is not in the image at all";
    EXPECT_NEAR(c.x, 60.0, 0.25);
    EXPECT_NEAR(c.y, 20.0, 0.25);
}

TEST(CameraConvention, NamesRoundTrip) {
    for (CameraConvention c : {CameraConvention::Nori, CameraConvention::Nori2015})
        EXPECT_EQ(parseCameraConvention(cameraConventionName(c)), c);
    EXPECT_FALSE(parseCameraConvention("mitsuba").has_value());
    EXPECT_FALSE(parseCameraConvention("").has_value());
}

}  // namespace
}  // namespace tessera
