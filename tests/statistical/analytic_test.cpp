// Integrators against closed-form answers, on tiny generated scenes.
//
// Geometry: a diffuse plane z = 0 (facing +z) and, for the disk cases, a regular polygon of
// radius r at height d centred above the origin. The camera sits at height d/2 looking
// straight down with a 0.5° field of view, so all of its 16 x 16 pixels see the plane within
// 0.0022 d of the origin (the closed forms change by < 1e-5 relative over that footprint).
// The box filter keeps each sample in its pixel, so pixel values are independent estimates
// with the same expectation.
//
// Significance: each Monte Carlo comparison is a two-sided t-test on the 256 pixel means at
// α = 0.001 (|t| < 3.34 with 255 dof), fixed seeds. Deterministic integrators (point lights)
// are compared to 1e-4 relative.
#include <gtest/gtest.h>

#include <cmath>

#include "../unit/test_util.h"
#include "stats.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

constexpr double kAlpha = 0.001;
constexpr int kPolygonSides = 512;

// The disk as an OBJ polygon (fan-triangulated by the loader), facing down (-z) so that it
// can be a one-sided area light shining onto the plane.
std::string diskObj(double r, double d) {
    std::string s;
    for (int i = 0; i < kPolygonSides; ++i) {
        // Clockwise seen from above: the winding's normal points down.
        double phi = -2 * M_PI * i / kPolygonSides;
        s += fmt::format("v {:.9g} {:.9g} {:.9g}\n", r * std::cos(phi), r * std::sin(phi), d);
    }
    s += "f";
    for (int i = 1; i <= kPolygonSides; ++i) s += fmt::format(" {}", i);
    return s + "\n";
}

struct SceneSetup {
    std::string integrator;  // <integrator> element
    std::string extra;       // more scene children
    double d = 1;            // height of the disk / light; the camera is at d/2
    int spp = 64;
    uint64_t seed = 1;
    std::string sampler = "independent";  // the sampler's plugin name
};

Image renderSetup(const testing::ScratchDir& dir, const SceneSetup& s) {
    dir.write("plane.obj", "v -20 -20 0\nv 20 -20 0\nv 20 20 0\nv -20 20 0\nf 1 2 3 4\n");
    std::string xml = fmt::format(
        "<scene>\n{}\n"
        "<camera type=\"perspective\"><float name=\"fov\" value=\"0.5\"/>"
        "<integer name=\"width\" value=\"16\"/><integer name=\"height\" value=\"16\"/>"
        "<transform name=\"toWorld\"><lookat origin=\"0,0,{}\" target=\"0,0,0\" "
        "up=\"0,1,0\"/></transform>"
        "<rfilter type=\"box\"/></camera>\n"
        "<sampler type=\"{}\"><integer name=\"sampleCount\" value=\"{}\"/></sampler>\n"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"plane.obj\"/>"
        "<bsdf type=\"diffuse\"><color name=\"albedo\" "
        "value=\"0.6\"/></bsdf></mesh>\n{}\n</scene>\n",
        s.integrator, s.d / 2, s.sampler, s.spp, s.extra);
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "analytic.xml", dir.path()));
    LocalRenderOptions o;
    o.seed = s.seed;
    o.threads = 2;
    return renderLocal(*scene, o).accumulator.resolve();
}

std::vector<double> channel(const Image& img, int c) {
    std::vector<double> v;
    for (size_t i = 0; i < img.rgb.size() / 3; ++i) v.push_back(img.rgb[3 * i + c]);
    return v;
}

::testing::AssertionResult agrees(const Image& img, double expected, const std::string& what) {
    stats::MeanEstimate e = stats::meanOf(channel(img, 0));
    double lim = stats::tThreshold(kAlpha, double(e.n - 1));
    if (e.stdError == 0) {
        if (std::abs(e.mean - expected) <= 1e-6 * std::max(1.0, expected))
            return ::testing::AssertionSuccess();
        return ::testing::AssertionFailure()
               << what << ": noiseless mean " << e.mean << " but expected " << expected;
    }
    double t = (e.mean - expected) / e.stdError;
    if (std::abs(t) < lim) return ::testing::AssertionSuccess() << what << ": t = " << t;
    return ::testing::AssertionFailure()
           << what << ": mean " << e.mean << " ± " << e.stdError << ", expected " << expected
           << ", t = " << t << " (limit " << lim << ")";
}

// Double-precision 3-vectors for the reference values (float loses the small angles).
struct D3 {
    double x, y, z;
};
double dot3(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
D3 cross3(D3 a, D3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double len(D3 a) { return std::sqrt(dot3(a, a)); }
D3 unit(D3 a) {
    double l = len(a);
    return {a.x / l, a.y / l, a.z / l};
}

// Vertices of the polygon as seen from the origin.
std::vector<D3> polygon(double r, double d) {
    std::vector<D3> v;
    for (int i = 0; i < kPolygonSides; ++i) {
        double phi = 2 * M_PI * i / kPolygonSides;
        v.push_back({r * std::cos(phi), r * std::sin(phi), d});
    }
    return v;
}

// Exact projected solid angle (cosine-weighted, about +z) of the polygon seen from the origin,
// by Lambert's formula; the disk's value is π r²/(d²+r²). Used so that the polygon's small
// deficit against the disk does not bias the test.
double projectedSolidAngle(double r, double d) {
    auto v = polygon(r, d);
    double s = 0;
    for (size_t i = 0; i < v.size(); ++i) {
        D3 a = unit(v[i]), b = unit(v[(i + 1) % v.size()]);
        D3 c = cross3(a, b);
        double gamma = std::atan2(len(c), dot3(a, b));
        s += gamma * unit(c).z;
    }
    return std::abs(s) / 2;
}

// Exact solid angle of the polygon from the origin (fan of triangles from its centre, each by
// Van Oosterom and Strackee); the disk's value is 2π(1 - d/√(d²+r²)).
double solidAngle(double r, double d) {
    auto v = polygon(r, d);
    D3 a{0, 0, d};
    double s = 0;
    for (size_t i = 0; i < v.size(); ++i) {
        D3 b = v[i], e = v[(i + 1) % v.size()];
        double la = len(a), lb = len(b), le = len(e);
        double num = dot3(a, cross3(b, e));
        double den = la * lb * le + dot3(a, b) * le + dot3(a, e) * lb + dot3(b, e) * la;
        s += 2 * std::atan2(std::abs(num), den);
    }
    return s;
}

TEST(Analytic, PolygonIsCloseToTheDisk) {
    for (auto [r, d] : {std::pair{1.0, 1.0}, std::pair{0.5, 2.0}}) {
        EXPECT_NEAR(projectedSolidAngle(r, d) / M_PI, r * r / (d * d + r * r), 1e-4);
        EXPECT_NEAR(solidAngle(r, d) / (2 * M_PI), 1 - d / std::sqrt(d * d + r * r), 1e-4);
    }
}

// Each disk case runs with the independent and the sobol sampler: with sobol every pixel has
// its own scramble, so pixel values stay independent estimates and the t-test holds.
struct DiskParam {
    double r, d;
    const char* sampler;
};
class DiskCase : public ::testing::TestWithParam<DiskParam> {};

// ao = 1 - (projected solid angle of the occluder)/π = d²/(d²+r²) for a disk.
TEST_P(DiskCase, AmbientOcclusion) {
    auto [r, d, sampler] = GetParam();
    testing::ScratchDir dir;
    dir.write("disk.obj", diskObj(r, d));
    SceneSetup s;
    s.integrator = "<integrator type=\"ao\"/>";
    s.extra = "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/></mesh>";
    s.d = d;
    s.sampler = sampler;
    Image img = renderSetup(dir, s);
    double expected = 1 - projectedSolidAngle(r, d) / M_PI;
    EXPECT_NEAR(expected, d * d / (d * d + r * r), 1e-4);
    EXPECT_TRUE(agrees(img, expected, "ao"));
}

// av = 1 - (solid angle of the occluder)/2π = d/√(d²+r²) when `length` reaches the disk.
TEST_P(DiskCase, AverageVisibility) {
    auto [r, d, sampler] = GetParam();
    testing::ScratchDir dir;
    dir.write("disk.obj", diskObj(r, d));
    SceneSetup s;
    s.integrator = "<integrator type=\"av\"><float name=\"length\" value=\"100\"/></integrator>";
    s.extra = "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/></mesh>";
    s.d = d;
    s.sampler = sampler;
    Image img = renderSetup(dir, s);
    double expected = 1 - solidAngle(r, d) / (2 * M_PI);
    EXPECT_NEAR(expected, d / std::sqrt(d * d + r * r), 1e-4);
    EXPECT_TRUE(agrees(img, expected, "av"));
}

// A disk light of radiance Le facing the plane: L = ρ Le r²/(d²+r²) (ρ/π times the irradiance
// π Le r²/(d²+r²)), for every unbiased direct-lighting strategy.
TEST_P(DiskCase, AreaLightDirect) {
    auto [r, d, sampler] = GetParam();
    testing::ScratchDir dir;
    dir.write("disk.obj", diskObj(r, d));
    const double rho = 0.6, Le = 3.0;
    double expected = rho / M_PI * Le * projectedSolidAngle(r, d);
    EXPECT_NEAR(expected, rho * Le * r * r / (d * d + r * r), 1e-3);
    for (const char* integ : {"direct_ems", "direct_mats", "direct_mis"}) {
        SceneSetup s;
        s.integrator = fmt::format("<integrator type=\"{}\"/>", integ);
        s.extra =
            "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/>"
            "<emitter type=\"area\"><color name=\"radiance\" value=\"3\"/></emitter></mesh>";
        s.d = d;
        s.spp = 128;
        s.seed = 7;
        s.sampler = sampler;
        Image img = renderSetup(dir, s);
        EXPECT_TRUE(agrees(img, expected, integ));
    }
}

// A one-sided light modelled with its winding facing up but vertex normals facing down emits
// downwards (it is oriented like its normals): light sampling, BSDF sampling (which finds it
// by intersection) and MIS must all agree on that orientation.
TEST(Analytic, AreaLightOrientedByVertexNormals) {
    const double r = 1.0, d = 1.0;
    testing::ScratchDir dir;
    std::string obj;
    for (int i = 0; i < kPolygonSides; ++i) {
        double phi = 2 * M_PI * i / kPolygonSides;  // counter-clockwise from above: faces up
        obj += fmt::format("v {:.9g} {:.9g} {:.9g}\n", r * std::cos(phi), r * std::sin(phi), d);
    }
    obj += "vn 0 0 -1\nf";
    for (int i = 1; i <= kPolygonSides; ++i) obj += fmt::format(" {}//1", i);
    dir.write("disk.obj", obj + "\n");
    double expected = 0.6 / M_PI * 3.0 * projectedSolidAngle(r, d);
    for (const char* integ : {"direct_ems", "direct_mats", "direct_mis"}) {
        SceneSetup s;
        s.integrator = fmt::format("<integrator type=\"{}\"/>", integ);
        s.extra =
            "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/>"
            "<emitter type=\"area\"><color name=\"radiance\" value=\"3\"/></emitter></mesh>";
        s.d = d;
        s.spp = 64;
        s.seed = 11;
        EXPECT_TRUE(agrees(renderSetup(dir, s), expected, integ));
    }
}

INSTANTIATE_TEST_SUITE_P(, DiskCase,
                         ::testing::Values(DiskParam{1.0, 1.0, "independent"},
                                           DiskParam{0.5, 2.0, "independent"},
                                           DiskParam{1.0, 1.0, "sobol"},
                                           DiskParam{0.5, 2.0, "sobol"}),
                         [](const auto& info) {
                             const DiskParam& p = info.param;
                             std::string name = p.r == 1.0 ? "r1_d1" : "r05_d2";
                             return std::string(p.sampler) == "sobol" ? name + "_sobol" : name;
                         });

// With `length` shorter than the way to the occluder nothing is ever occluded: exactly 1.
TEST(Analytic, AverageVisibilityBeyondLengthIsOne) {
    testing::ScratchDir dir;
    dir.write("disk.obj", diskObj(1.0, 1.0));
    SceneSetup s;
    s.integrator = "<integrator type=\"av\"><float name=\"length\" value=\"0.99\"/></integrator>";
    s.extra = "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/></mesh>";
    Image img = renderSetup(dir, s);
    for (float v : img.rgb) ASSERT_EQ(v, 1.0f);
}

// A point light of power Φ at height d over a diffuse plane of albedo ρ:
// L = ρ/π · Φ/(4π d²). Both point-light strategies are deterministic here.
TEST(Analytic, PointLightOverDiffusePlane) {
    testing::ScratchDir dir;
    const double rho = 0.6, phi = 50.0, d = 2.0;
    double expected = rho / M_PI * phi / (4 * M_PI * d * d);
    for (const char* integ : {"direct", "direct_ems", "direct_mis"}) {
        SceneSetup s;
        s.integrator = fmt::format("<integrator type=\"{}\"/>", integ);
        s.extra = fmt::format(
            "<emitter type=\"point\"><point name=\"position\" value=\"0,0,{}\"/>"
            "<color name=\"power\" value=\"{}\"/></emitter>",
            d, phi);
        s.d = d;
        s.spp = 4;
        Image img = renderSetup(dir, s);
        for (size_t i = 0; i < img.rgb.size(); ++i)
            ASSERT_NEAR(img.rgb[i], expected, 1e-4 * expected) << integ << " value " << i;
    }
    // BSDF sampling can never hit a point light.
    SceneSetup s;
    s.integrator = "<integrator type=\"direct_mats\"/>";
    s.extra = fmt::format(
        "<emitter type=\"point\"><point name=\"position\" value=\"0,0,{}\"/>"
        "<color name=\"power\" value=\"{}\"/></emitter>",
        d, phi);
    s.d = d;
    s.spp = 4;
    for (float v : renderSetup(dir, s).rgb) ASSERT_EQ(v, 0.0f);
}

// Nori's `simple` integrator: L = Φ/(4π²) · cos θ / d² (white diffuse surface).
TEST(Analytic, SimpleIntegrator) {
    testing::ScratchDir dir;
    const double phi = 30.0, d = 1.5;
    SceneSetup s;
    s.integrator = fmt::format(
        "<integrator type=\"simple\"><point name=\"position\" value=\"0,0,{}\"/>"
        "<color name=\"energy\" value=\"{}\"/></integrator>",
        d, phi);
    s.d = d;
    s.spp = 4;
    Image img = renderSetup(dir, s);
    double expected = phi / (4 * M_PI * M_PI) / (d * d);
    for (float v : img.rgb) ASSERT_NEAR(v, expected, 1e-4 * expected);
}

// The point light is occluded by the disk placed between it and the plane.
TEST(Analytic, PointLightShadow) {
    testing::ScratchDir dir;
    dir.write("disk.obj", diskObj(0.5, 1.0));
    SceneSetup s;
    s.integrator = "<integrator type=\"direct\"/>";
    s.extra =
        "<emitter type=\"point\"><point name=\"position\" value=\"0,0,2\"/>"
        "<color name=\"power\" value=\"10\"/></emitter>"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"disk.obj\"/></mesh>";
    s.d = 1.0;
    for (float v : renderSetup(dir, s).rgb) ASSERT_EQ(v, 0.0f);
}

}  // namespace
}  // namespace tessera
