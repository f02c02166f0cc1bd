// χ² goodness-of-fit tests of the warps against their own density functions, in the manner of
// Nori's warptest: draw N samples through the warp, histogram them, and compare with the
// counts the density function predicts for every cell (integrated with Gauss-Legendre
// quadrature on cells whose edges lie on the density's discontinuities, so the expectation
// is exact to rounding).
//
// Significance: the five warp tests form one family at α = 0.01, each tested at the Šidák
// level 1 - (1 - 0.01)^(1/5) ≈ 0.00201. Seeds are fixed, so the outcome is deterministic;
// a correct warp with a random seed would fail with probability ≤ α.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "../unit/test_util.h"
#include "stats.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/nori_tests/hypothesis.h"
#include "tessera/render/scene/object.h"

namespace tessera {
namespace {

using stats::Uniform;

constexpr int kSamples = 1000000;

// One test of the family of five at α = 0.01 (Šidák-corrected inside chi2Test); cells
// expecting fewer than 5 samples are pooled.
hypothesis::Result chi2(const std::vector<double>& observed, const std::vector<double>& expected) {
    return hypothesis::chi2Test(observed, expected, kSamples, 5.0, 0.01, 5);
}

std::string describe(const hypothesis::Result& r) {
    return fmt::format("chi2 = {:.6g}, dof = {}, p = {:.3g} (level {:.3g}) {}", r.statistic, r.dof,
                       r.pValue, r.alpha, r.message);
}

// Directions are binned in (z = cos θ, φ): the measure dω = dz dφ, so the expected count of
// a cell is N ∫∫ pdf dz dφ.
struct SphereHistogram {
    static constexpr int kZ = 20, kPhi = 40;
    std::vector<double> counts = std::vector<double>(kZ * kPhi, 0.0);
    size_t rejected = 0;  // not unit length
    void add(const Vector3f& v) {
        if (std::abs(norm(v) - 1.0f) > 1e-4f) {
            ++rejected;
            return;
        }
        double z = std::clamp(double(v.z), -1.0, 1.0);
        double phi = std::atan2(double(v.y), double(v.x));
        if (phi < 0) phi += 2 * M_PI;
        int iz = std::min(kZ - 1, int((z + 1) / 2 * kZ));
        int ip = std::min(kPhi - 1, int(phi / (2 * M_PI) * kPhi));
        counts[iz * kPhi + ip] += 1;
    }
    static std::vector<double> expected(const std::function<float(const Vector3f&)>& pdf, double n,
                                        double* total) {
        std::vector<double> e(kZ * kPhi);
        *total = 0;
        for (int iz = 0; iz < kZ; ++iz)
            for (int ip = 0; ip < kPhi; ++ip) {
                double z0 = -1 + 2.0 * iz / kZ, z1 = -1 + 2.0 * (iz + 1) / kZ;
                double p0 = 2 * M_PI * ip / kPhi, p1 = 2 * M_PI * (ip + 1) / kPhi;
                double v = stats::integrate2D(
                    [&](double z, double phi) {
                        double r = std::sqrt(std::max(0.0, 1 - z * z));
                        return double(pdf(Vector3f(float(r * std::cos(phi)),
                                                   float(r * std::sin(phi)), float(z))));
                    },
                    z0, z1, p0, p1);
                e[iz * kPhi + ip] = n * v;
                *total += v;
            }
        return e;
    }
};

void checkSphereWarp(const char* name, const std::function<Vector3f(const Point2f&)>& warp,
                     const std::function<float(const Vector3f&)>& pdf, uint64_t seed) {
    Uniform u(seed);
    SphereHistogram h;
    for (int i = 0; i < kSamples; ++i) {
        float a = u(), b = u();
        h.add(warp(Point2f(a, b)));
    }
    EXPECT_EQ(h.rejected, 0u) << name << ": samples that are not unit vectors";
    double total = 0;
    auto exp = SphereHistogram::expected(pdf, kSamples, &total);
    // The density must integrate to one over the sphere.
    EXPECT_NEAR(total, 1.0, 1e-4) << name;
    hypothesis::Result r = chi2(h.counts, exp);
    EXPECT_TRUE(r.passed) << name << ": " << describe(r);
}

TEST(WarpChi2, UniformSphere) {
    checkSphereWarp("uniform sphere", warp::squareToUniformSphere, warp::squareToUniformSpherePdf,
                    1);
}

TEST(WarpChi2, UniformHemisphere) {
    checkSphereWarp("uniform hemisphere", warp::squareToUniformHemisphere,
                    warp::squareToUniformHemispherePdf, 2);
}

TEST(WarpChi2, CosineHemisphere) {
    checkSphereWarp("cosine hemisphere", warp::squareToCosineHemisphere,
                    warp::squareToCosineHemispherePdf, 3);
}

// The disk is binned in (r², φ), where the uniform density is flat: dA = ½ d(r²) dφ. Samples
// outside the unit disk go to an extra cell whose expectation is what the pdf puts there (0).
TEST(WarpChi2, SquareToUniformDisk) {
    constexpr int kR = 20, kPhi = 40;
    std::vector<double> counts(kR * kPhi + 1, 0.0), exp(kR * kPhi + 1, 0.0);
    Uniform u(4);
    for (int i = 0; i < kSamples; ++i) {
        float a = u(), b = u();
        Point2f p = warp::squareToUniformDisk(Point2f(a, b));
        double r2 = double(p.x) * p.x + double(p.y) * p.y;
        if (r2 > 1.0 + 1e-6) {
            counts.back() += 1;
            continue;
        }
        double phi = std::atan2(double(p.y), double(p.x));
        if (phi < 0) phi += 2 * M_PI;
        int ir = std::min(kR - 1, int(r2 * kR));
        int ip = std::min(kPhi - 1, int(phi / (2 * M_PI) * kPhi));
        counts[ir * kPhi + ip] += 1;
    }
    double total = 0;
    for (int ir = 0; ir < kR; ++ir)
        for (int ip = 0; ip < kPhi; ++ip) {
            double v = stats::integrate2D(
                [&](double r2, double phi) {
                    double r = std::sqrt(r2);
                    return 0.5 * warp::squareToUniformDiskPdf(
                                     Point2f(float(r * std::cos(phi)), float(r * std::sin(phi))));
                },
                double(ir) / kR, double(ir + 1) / kR, 2 * M_PI * ip / kPhi,
                2 * M_PI * (ip + 1) / kPhi);
            exp[ir * kPhi + ip] = kSamples * v;
            total += v;
        }
    EXPECT_NEAR(total, 1.0, 1e-4);
    EXPECT_EQ(warp::squareToUniformDiskPdf(Point2f(0.8f, 0.8f)), 0.0f);
    hypothesis::Result r = chi2(counts, exp);
    EXPECT_TRUE(r.passed) << describe(r);
}

// Area of a convex polygon clipped to an axis-aligned rectangle (Sutherland-Hodgman).
double clippedArea(std::vector<std::array<double, 2>> poly, double x0, double x1, double y0,
                   double y1) {
    auto clip = [&](int axis, double bound, bool keepBelow) {
        std::vector<std::array<double, 2>> out;
        for (size_t i = 0; i < poly.size(); ++i) {
            auto a = poly[i], b = poly[(i + 1) % poly.size()];
            bool ina = keepBelow ? a[axis] <= bound : a[axis] >= bound;
            bool inb = keepBelow ? b[axis] <= bound : b[axis] >= bound;
            if (ina) out.push_back(a);
            if (ina != inb) {
                double t = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push_back({a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])});
            }
        }
        poly = out;
    };
    clip(0, x0, false);
    if (!poly.empty()) clip(0, x1, true);
    if (!poly.empty()) clip(1, y0, false);
    if (!poly.empty()) clip(1, y1, true);
    double a = 0;
    for (size_t i = 0; i < poly.size(); ++i) {
        auto p = poly[i], q = poly[(i + 1) % poly.size()];
        a += p[0] * q[1] - q[0] * p[1];
    }
    return std::abs(a) / 2;
}

// Mesh::samplePosition must be uniform by area over the mesh: three triangles of different
// sizes (and one degenerate one, which must never be chosen) in the plane z = 1, histogrammed
// on a 30 x 30 grid; each cell expects N × (area of mesh in the cell) / (total area).
TEST(WarpChi2, TriangleAreaSampling) {
    testing::ScratchDir dir;
    dir.write("tris.obj",
              "v 0 0 1\nv 1 0 1\nv 0 1 1\n"        // area 0.5
              "v 1.5 0 1\nv 3 0.2 1\nv 2 2.5 1\n"  // area 1.825
              "v 0 1.5 1\nv 1 1.5 1\nv 0.2 3 1\n"  // area 0.75
              "v 2 0 1\nv 2.5 0 1\nv 3 0 1\n"      // degenerate
              "f 1 2 3\nf 4 5 6\nf 7 8 9\nf 10 11 12\n");
    PropertyList p;
    p.setBaseDir(dir.path());
    p.setString("filename", "tris.obj");
    auto mesh = std::static_pointer_cast<Mesh>(ObjectFactory::create("mesh/obj", p));
    mesh->activate();
    mesh->buildAreaDistribution();
    std::vector<std::vector<std::array<double, 2>>> tris = {
        {{0, 0}, {1, 0}, {0, 1}}, {{1.5, 0}, {3, 0.2}, {2, 2.5}}, {{0, 1.5}, {1, 1.5}, {0.2, 3}}};
    double area = 0.5 + 1.825 + 0.75;
    EXPECT_NEAR(mesh->surfaceArea(), area, 1e-5);

    constexpr int kN = 30;
    const double lo = 0, hi = 3;
    std::vector<double> counts(kN * kN + 1, 0.0), exp(kN * kN + 1, 0.0);
    Uniform u(5);
    for (int i = 0; i < kSamples; ++i) {
        float a = u(), b = u();
        MeshSample s = mesh->samplePosition(Point2f(a, b));
        ASSERT_NEAR(s.pdfArea, 1.0 / area, 1e-6);
        ASSERT_NEAR(s.p.z, 1.0f, 1e-6f);
        ASSERT_NEAR(s.n.z, 1.0f, 1e-6f);
        // The degenerate triangle is the segment y = 0, x in [2, 3]: never sampled.
        ASSERT_FALSE(s.p.y == 0.0f && s.p.x >= 2.0f) << "sampled the degenerate triangle";
        int ix = int((s.p.x - lo) / (hi - lo) * kN), iy = int((s.p.y - lo) / (hi - lo) * kN);
        if (ix < 0 || iy < 0 || ix >= kN || iy >= kN) {
            counts.back() += 1;
            continue;
        }
        counts[iy * kN + ix] += 1;
    }
    double total = 0;
    for (int iy = 0; iy < kN; ++iy)
        for (int ix = 0; ix < kN; ++ix) {
            double x0 = lo + (hi - lo) * ix / kN, x1 = lo + (hi - lo) * (ix + 1) / kN;
            double y0 = lo + (hi - lo) * iy / kN, y1 = lo + (hi - lo) * (iy + 1) / kN;
            double a = 0;
            for (auto& t : tris) a += clippedArea(t, x0, x1, y0, y1);
            exp[iy * kN + ix] = kSamples * a / area;
            total += a;
        }
    EXPECT_NEAR(total, area, 1e-9);
    hypothesis::Result r = chi2(counts, exp);
    EXPECT_TRUE(r.passed) << describe(r);
}

// The test can fail: a warp that is not uniform (r = s instead of r = sqrt(s)) is rejected.
TEST(WarpChi2, DetectsAWrongWarp) {
    auto wrong = [](const Point2f& s) {
        float z = s.x * s.x;  // too many samples near the pole
        float r = std::sqrt(std::max(0.0f, 1 - z * z)), phi = 2 * float(M_PI) * s.y;
        return Vector3f(r * std::cos(phi), r * std::sin(phi), z);
    };
    Uniform u(6);
    SphereHistogram h;
    for (int i = 0; i < kSamples; ++i) {
        float a = u(), b = u();
        h.add(wrong(Point2f(a, b)));
    }
    double total;
    auto exp = SphereHistogram::expected(warp::squareToUniformHemispherePdf, kSamples, &total);
    EXPECT_LT(chi2(h.counts, exp).pValue, 1e-6);
}

}  // namespace
}  // namespace tessera
