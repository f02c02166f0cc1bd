// Cases 7, 8 and 10 of the suite (docs/stability.md): lights at extreme sizes, distances and
// angles, checked by estimating Li along one ray that hits a white (albedo 1) diffuse receiver at
// the origin, whose outgoing radiance is E / pi with E the irradiance computed here in closed form.
#include <gtest/gtest.h>

#include <cmath>

#include "harness.h"
#include "scenes.h"
#include "tessera/render/core/ray.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/scene/scene.h"

namespace stab {
namespace {

struct V3 {
    double x, y, z;
};
double dotd(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
V3 crossd(V3 a, V3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
V3 unit(V3 a) {
    double l = std::sqrt(dotd(a, a));
    return {a.x / l, a.y / l, a.z / l};
}

// Irradiance at the origin (normal +z) from a Lambertian polygon of radiance L lying wholly
// above the horizon: Lambert's formula E = L/2 |sum_i angle_i (n . unit(v_i x v_i+1))|.
double polygonIrradiance(const std::vector<V3>& poly, double L) {
    double s = 0;
    for (size_t i = 0; i < poly.size(); ++i) {
        V3 a = unit(poly[i]), b = unit(poly[(i + 1) % poly.size()]);
        V3 c = crossd(a, b);
        double cl = std::sqrt(dotd(c, c));
        if (cl == 0) continue;
        double ang = std::atan2(cl, dotd(a, b));
        s += ang * c.z / cl;
    }
    return 0.5 * L * std::abs(s);
}

Point3f toF(V3 a) { return Point3f(float(a.x), float(a.y), float(a.z)); }

std::string receiverXml(const std::string& tag, float half) {
    MeshData recv;
    recv.addQuad({-half, -half, 0}, {half, -half, 0}, {half, half, 0}, {-half, half, 0});  // +z
    writeObj(workDir() + "/recv_" + tag + ".obj", recv);
    return meshXml("recv_" + tag + ".obj", diffuse(1.0f));
}

std::string quadLightXml(const std::string& tag, const std::vector<V3>& q, float L) {
    MeshData m;
    m.addQuad(toF(q[0]), toF(q[1]), toF(q[2]), toF(q[3]));
    writeObj(workDir() + "/light_" + tag + ".obj", m);
    return meshXml("light_" + tag + ".obj", diffuse(0), areaLight(L));
}

std::string dummyCamera() {
    return cameraXml({0.3f, 0.2f, 5}, {0, 0, 0}, {0, 1, 0}, 10, 8, 8, 1e-6f, 1e4f);
}

// The query ray: from above, aimed at the origin of the receiver.
Ray3f queryRay(float height = 5) {
    Point3f o(0.3f * height / 5, 0.2f * height / 5, height);
    return Ray3f(o, normalize(Point3f(0, 0, 0) - o), 0, kInfinity);
}

struct Check {
    double expected, measured, tol;
    bool pass;
};
Check checkEstimate(const Estimate& e, double expected, double relFloat, int m = 1) {
    // Noise bound from the measured standard error plus a float-rounding allowance for the
    // nearly noiseless estimators (relative to the expected value).
    double tol = zCritical(kAlpha, m) * e.se + relFloat * std::abs(expected);
    return {expected, e.mean, tol, std::abs(e.mean - expected) <= tol && e.invalid == 0};
}

// Case 7: a 1e-3-wide light of radiance 1e6 and a 1-wide light of radiance 1 have the same
// power; 100 away they give the same irradiance (to 1e-4, and each its exact value).
TEST(Lights, TinyBrightVsLargeDim) {
    double values[2];
    int i = 0;
    for (auto [side, L] : {std::pair{1e-3, 1e6}, std::pair{1.0, 1.0}}) {
        double h = side / 2, D = 100;
        // Counter-clockwise seen from below: the light faces -z, towards the receiver.
        std::vector<V3> q = {{-h, -h, D}, {-h, h, D}, {h, h, D}, {h, -h, D}};
        std::string tag = fmt::format("tiny{}", i);
        auto scene = loadGenerated("lights_" + tag,
                                   sceneXml("direct_ems", 1, dummyCamera(),
                                            receiverXml(tag, 2) + quadLightXml(tag, q, float(L))));
        double E = polygonIrradiance(q, L);
        Estimate e = estimateLi(*scene, queryRay(), 20000, 71 + i);
        Check c = checkEstimate(e, E / M_PI, 1e-4);
        values[i] = e.mean;
        Row r;
        r.caseId = fmt::format("7 light side {} radiance {}, at 100", fmtf(side), fmtf(L));
        r.expected = fmt::format("{:.6e}", c.expected);
        r.measured = fmt::format("{:.6e} (se {:.1e})", c.measured, e.se);
        r.tolerance = fmt::format("{:.1e}", c.tol);
        r.invalid = e.invalid;
        r.pass = c.pass;
        record(r);
        EXPECT_TRUE(c.pass) << r.caseId;
        ++i;
    }
    double ratio = values[0] / values[1];
    Row r;
    r.caseId = "7 tiny/large irradiance ratio";
    r.expected = "1 (same power)";
    r.measured = fmt::format("{:.6f}", ratio);
    r.tolerance = "2e-4";
    r.pass = std::abs(ratio - 1) <= 2e-4;
    record(r);
    EXPECT_TRUE(r.pass) << ratio;
}

// Case 8: point light of intensity 1 at distance d, angle theta: E = cos(theta) / d^2.
// `direct` is deterministic for a point light, so the tolerance is float rounding only.
TEST(Lights, PointLightInverseSquare) {
    int k = 0;
    for (double d : {1e-3, 1e-1, 1.0, 1e1, 1e3})
        for (double thDeg : {0.0, 60.0}) {
            double th = thDeg * M_PI / 180;
            V3 pos = {d * std::sin(th), 0, d * std::cos(th)};
            std::string light = fmt::format(
                "  <emitter type=\"point\">\n    <point name=\"position\" value=\"{0}\"/>\n"
                "    <color name=\"power\" value=\"{1},{1},{1}\"/>\n  </emitter>\n",
                vec(toF(pos)), fmtf(4 * M_PI));
            std::string tag = fmt::format("pt{}", k++);
            auto scene = loadGenerated(
                "lights_" + tag,
                sceneXml("direct", 1, dummyCamera(), receiverXml(tag, float(2 * d)) + light));
            double E = std::cos(th) / (d * d);
            Estimate e = estimateLi(*scene, queryRay(float(3 * d)), 4, 80 + k);
            Check c = checkEstimate(e, E / M_PI, 1e-4);
            Row r;
            r.caseId = fmt::format("8 point light d={} θ={}°", fmtf(d), fmtf(thDeg));
            r.expected = fmt::format("{:.6e}", c.expected);
            r.measured = fmt::format("{:.6e}", c.measured);
            r.tolerance = "1e-4 relative";
            r.invalid = e.invalid;
            r.pass = c.pass;
            record(r);
            EXPECT_TRUE(c.pass) << r.caseId << " " << c.measured;
        }
}

// Case 8: a point light 1e-6 above a surface and exactly on it: the image of the surface
// around it stays finite (its peak is huge but a float).
TEST(Lights, PointLightOnSurface) {
    for (float h : {1e-6f, 0.0f})
        for (const char* integ : {"direct", "direct_ems", "direct_mis"}) {
            std::string light = fmt::format(
                "  <emitter type=\"point\">\n    <point name=\"position\" value=\"0,0,{}\"/>\n"
                "    <color name=\"power\" value=\"1,1,1\"/>\n  </emitter>\n",
                fmtf(h));
            std::string tag = fmt::format("ptsurf_{}_{}", h > 0, integ);
            std::string cam = cameraXml({0, 0, 0.01f}, {0, 0, 0}, {0, 1, 0}, 30, 24, 24, 1e-6f, 10);
            auto scene = loadGenerated("lights_" + tag,
                                       sceneXml(integ, 4, cam, receiverXml(tag, 1.0f) + light));
            RenderResult res = render(*scene, 90);
            double maxv = 0;
            bool finite = true;
            for (float v : res.img.rgb) {
                finite &= std::isfinite(v) && v >= 0;
                maxv = std::max(maxv, double(v));
            }
            Row r;
            r.caseId = fmt::format("8 point light {} the surface, {}",
                                   h > 0 ? "1e-6 above" : "exactly on", integ);
            r.expected = h > 0 ? "finite, > 0" : "finite";
            r.measured = fmt::format("max {:.3g}", maxv);
            r.tolerance = "-";
            r.invalid = res.invalid;
            r.pass = finite && res.invalid == 0 && (h == 0 || maxv > 0);
            record(r);
            EXPECT_TRUE(r.pass) << r.caseId;
        }
}

// Case 10: a 2 x 2 light 2 away whose normal makes cos = 0, 1e-4, 1e-2 with the direction
// to the receiver: the estimate of each direct integrator matches Lambert's formula.
TEST(Lights, GrazingLight) {
    const double elev = 30 * M_PI / 180;
    V3 w = {std::sin(elev), 0, std::cos(elev)};  // receiver -> light centre
    V3 C = {2 * w.x, 2 * w.y, 2 * w.z};
    int k = 0;
    for (double c : {0.0, 1e-4, 1e-2}) {
        V3 y = {0, 1, 0};
        V3 n = {-w.x * c + y.x * std::sqrt(1 - c * c), -w.y * c + y.y * std::sqrt(1 - c * c),
                -w.z * c + y.z * std::sqrt(1 - c * c)};
        V3 e1 = unit(crossd(w, y)), e2 = crossd(n, e1);
        auto P = [&](double a, double b) {
            return V3{C.x + a * e1.x + b * e2.x, C.y + a * e1.y + b * e2.y,
                      C.z + a * e1.z + b * e2.z};
        };
        std::vector<V3> q = {P(-1, -1), P(1, -1), P(1, 1), P(-1, 1)};  // e1 x e2 = n
        double E = polygonIrradiance(q, 1.0);
        for (const char* integ : {"direct_ems", "direct_mis", "direct_mats"}) {
            std::string tag = fmt::format("graze{}_{}", k, integ);
            auto scene = loadGenerated("lights_" + tag,
                                       sceneXml(integ, 1, dummyCamera(),
                                                receiverXml(tag, 0.5f) + quadLightXml(tag, q, 1)));
            uint64_t n = std::string(integ) == "direct_mats" ? 4000000 : 200000;
            Estimate e = estimateLi(*scene, queryRay(), n, 100 + k);
            Check ch = checkEstimate(e, E / M_PI, 1e-3);
            // At cos = 0 the light is seen exactly edge-on: allow the rounding of the plane
            // (a 1e-7 relative tilt) but nothing more.
            if (c == 0) ch.tol += 1e-7, ch.pass = std::abs(e.mean) <= ch.tol && e.invalid == 0;
            Row r;
            r.caseId = fmt::format("10 grazing light cos={} {}", fmtf(c), integ);
            r.expected = fmt::format("{:.5e}", ch.expected);
            r.measured = fmt::format("{:.5e} (se {:.1e})", ch.measured, e.se);
            r.tolerance = fmt::format("{:.1e}", ch.tol);
            r.invalid = e.invalid;
            r.pass = ch.pass;
            record(r);
            EXPECT_TRUE(ch.pass) << r.caseId;
        }
        ++k;
    }
}

}  // namespace
}  // namespace stab
