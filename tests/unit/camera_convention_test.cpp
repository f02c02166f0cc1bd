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

#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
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
    auto scene =
        std::static_pointer_cast<Scene>(loadSceneString(xml, "square.xml", dir.path(), po));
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

// The EXR header's matrices must say where the camera put things: the square's centre
// projects through worldToNDC onto the pixel position worked out above, in both conventions,
// and a point on any camera ray projects back onto the film position it was sampled at.
TEST(CameraConvention, HeaderMatricesProjectWhereTheCameraLooks) {
    const std::string xml = R"(<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <float name="fov" value="90"/>
    <integer name="width" value="100"/>
    <integer name="height" value="50"/>
    <transform name="toWorld"><lookat origin="0,0,0" target="0,0,1" up="0,1,0"/></transform>
  </camera>
</scene>)";
    const std::string tilted = R"(<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <float name="fov" value="40"/>
    <integer name="width" value="64"/>
    <integer name="height" value="48"/>
    <transform name="toWorld"><lookat origin="1,2,3" target="-1,0.5,-2" up="0.2,1,0"/></transform>
  </camera>
</scene>)";
    auto project = [](const std::array<float, 16>& m, const Point3f& p) {
        float v[4];
        for (int r = 0; r < 4; ++r)
            v[r] = m[size_t(4 * r)] * p.x + m[size_t(4 * r + 1)] * p.y +
                   m[size_t(4 * r + 2)] * p.z + m[size_t(4 * r + 3)];
        return Point2f(v[0] / v[3], v[1] / v[3]);
    };
    testing::ScratchDir dir;
    for (CameraConvention c : {CameraConvention::Nori, CameraConvention::Nori2015}) {
        SCOPED_TRACE(cameraConventionName(c));
        ParseOptions po;
        po.cameraConvention = c;
        auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "s.xml", dir.path(), po));
        std::array<float, 16> w2c{}, ndc{};
        ASSERT_TRUE(scene->camera()->headerMatrices(w2c, ndc));
        Point2f q = project(ndc, Point3f(1, 0.5f, 5));
        EXPECT_NEAR(q.x, c == CameraConvention::Nori ? 0.4 : 0.6, 1e-5);
        EXPECT_NEAR(q.y, 0.4, 1e-5);
        // The lookat is the identity here: world-to-camera leaves the point where it is.
        EXPECT_NEAR(w2c[0] * 1 + w2c[1] * 0.5f + w2c[2] * 5 + w2c[3], 1.0, 1e-5);

        auto cam =
            std::static_pointer_cast<Scene>(loadSceneString(tilted, "t.xml", dir.path(), po));
        ASSERT_TRUE(cam->camera()->headerMatrices(w2c, ndc));
        for (Point2f film : {Point2f(3.5f, 7.25f), Point2f(60.f, 2.f), Point2f(32.f, 24.f)}) {
            Ray3f ray;
            cam->camera()->sampleRay(ray, film, Point2f(0.5f, 0.5f));
            Point2f back = project(ndc, ray(7.0f));
            EXPECT_NEAR(back.x, film.x / 64.0, 1e-4);
            EXPECT_NEAR(back.y, film.y / 48.0, 1e-4);
        }
    }
}

TEST(CameraConvention, NamesRoundTrip) {
    for (CameraConvention c : {CameraConvention::Nori, CameraConvention::Nori2015})
        EXPECT_EQ(parseCameraConvention(cameraConventionName(c)), c);
    EXPECT_FALSE(parseCameraConvention("mitsuba").has_value());
    EXPECT_FALSE(parseCameraConvention("").has_value());
}

}  // namespace
}  // namespace tessera
