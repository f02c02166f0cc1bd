// Cases of the suite (docs/stability.md) that need the path tracers: glass furnaces and the
// index-matched sphere (5), microfacet limits (6), Russian roulette with depth caps (9), and the
// path tracers in the scale and closed-box cases.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "harness.h"
#include "scenes.h"
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/ray.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/integrators/montecarlo.h"
#include "tessera/render/render/training.h"
#include "tessera/render/scene/proplist.h"
#include "tessera/render/scene/scene.h"

namespace stab {
namespace {

const char* kPathTracers[] = {"path_mats", "path_ems", "path_mis"};

// A closed cube [-2, 2]^3, facing inwards, that emits radiance 1 and reflects with `albedo`.
std::string furnaceWalls(const std::string& tag, float albedo) {
    writeObj(workDir() + "/furnace_" + tag + ".obj", cube({0, 0, 0}, {2, 2, 2}, 0, true));
    return meshXml("furnace_" + tag + ".obj", diffuse(albedo), areaLight(1));
}

std::string cameraInside() {
    return cameraXml({0.3f, -0.2f, 1.5f}, {0, 0, 0}, {0, 1, 0}, 30, 8, 8, 1e-4f, 100);
}

// Mean of several rays' estimates (equal weights) and its standard error.
Estimate combine(const std::vector<Estimate>& es) {
    Estimate c;
    double v = 0;
    for (const Estimate& e : es) {
        c.mean += e.mean / es.size();
        v += e.se * e.se / double(es.size() * es.size());
        c.invalid += e.invalid;
        c.n += e.n;
    }
    c.se = std::sqrt(v);
    return c;
}

Row zRow(const std::string& id, double expected, const Estimate& e, int m = 1, double extraTol = 0,
         const char* extraWhat = "float") {
    double zc = zCritical(kAlpha, m), tol = zc * e.se + extraTol;
    Row r;
    r.caseId = id;
    r.expected = fmt::format("{:.4f}", expected);
    r.measured = fmt::format("{:.4f} (se {:.1e})", e.mean, e.se);
    r.tolerance = fmt::format("±{:.1e} ({:.2f} se{}{})", tol, zc, extraTol > 0 ? " + " : "",
                              extraTol > 0 ? extraWhat : "");
    r.invalid = e.invalid;
    r.pass = std::abs(e.mean - expected) <= tol && e.invalid == 0 && e.se > 0;
    return r;
}

// Case 5: a lossless glass sphere in a closed white furnace (walls: albedo 0.5, radiance 1)
// changes nothing: L = 1 / (1 - 0.5) = 2 along rays through the sphere's centre, its
// middle and its rim, for IOR 1.5, 10 and 1000 (internal reflection at 1000 is extreme).
TEST(Paths, GlassFurnace) {
    uint64_t seed = 500;
    for (float ior : {1.5f, 10.0f, 1000.0f})
        for (const char* integ : {"path_mis", "path_mats", "path_guided"}) {
            // Radial vertex normals: light refracted into a faceted sphere would be trapped
            // by total internal reflection between facets far longer than in a sphere.
            MeshData sph = uvSphere({0, 0, 0}, 0.8f);
            for (const Point3f& q : sph.p) sph.n.push_back(normalize(q));
            writeObj(workDir() + "/glass_sphere.obj", sph);
            std::string body =
                furnaceWalls("glass", 0.5f) +
                meshXml("glass_sphere.obj",
                        fmt::format("    <bsdf type=\"dielectric\"><float name=\"intIOR\" "
                                    "value=\"{}\"/><float name=\"extIOR\" value=\"1\"/></bsdf>\n",
                                    fmtf(ior)));
            std::string tag = fmt::format("glassfurnace_{}_{}", fmtf(ior), integ);
            auto scene =
                loadGenerated(tag, sceneXml(integratorXml(integ), 1, cameraInside(), body));
            // The guided path tracer samples from what it learnt over the whole image.
            tessera::trainIntegrator(*scene, 64, {.tileSize = 8, .seed = seed, .onIteration = {}});
            std::vector<Estimate> es;
            int k = 0;
            for (float off : {0.0f, 0.4f, 0.79f}) {
                Point3f o(off, 0, 1.9f);
                es.push_back(estimateLi(*scene, Ray3f(o, Vector3f(0, 0, -1)), 48000, seed + k++));
            }
            seed += 10;
            // At IOR 1000 the internal reflectance passes the Russian roulette cap: the
            // estimator's variance is infinite (docs/stability.md), so its standard error
            // understates the spread of the mean; the case allows 1% relative beyond it.
            const double heavyTail = ior > 100 ? 0.01 * 2.0 : 0.0;
            Row r = zRow(fmt::format("5 glass furnace IOR {} {}", fmtf(ior), integ), 2.0,
                         combine(es), 1, heavyTail, "1% heavy tail");
            record(r);
            EXPECT_TRUE(r.pass) << r.caseId << " " << r.measured;
        }
}

// Case 5: an index-matched (IOR 1) glass sphere in the Cornell box renders like no sphere.
TEST(Paths, IndexMatchedSphere) {
    BoxOptions o;
    o.integrator = "path_mis";
    o.spp = 128;
    auto none = loadGenerated("eta1_none", cornellBox("eta1_none", o));
    o.sphereIOR = 1.0f;
    auto matched = loadGenerated("eta1_sphere", cornellBox("eta1_sphere", o));
    RenderResult a = render(*none, 41), b = render(*matched, 42);
    Comparison c = compareRenders(a.img, b.img);
    Row r;
    r.caseId = "5 IOR 1 sphere vs no sphere (path_mis)";
    r.expected = fmt::format("mean {:.4f} (no sphere)", c.meanA);
    r.measured = fmt::format("mean {:.4f}, max|z| {:.2f}", c.meanB, c.maxAbsZ);
    r.tolerance = fmt::format("|z| <= {:.2f} (16 blocks)", c.zCrit);
    r.invalid = a.invalid + b.invalid;
    r.pass = c.pass && r.invalid == 0;
    record(r);
    EXPECT_TRUE(r.pass) << r.measured;
}

// Case 6a: alpha 1e-4 renders like a mirror. The microfacet model has a dielectric Fresnel
// coating, so the comparison uses kd = 0 and intIOR 1e4 (F > 0.9996 at every angle).
TEST(Paths, MicrofacetNearMirror) {
    auto scene = [&](const std::string& tag, const std::string& bsdf) {
        MeshData floor;
        floor.addQuad({-1, 0, -1}, {-1, 0, 1}, {1, 0, 1}, {1, 0, -1});  // +y
        writeObj(workDir() + "/mf_floor.obj", floor);
        MeshData wall;  // a coloured wall behind, seen in the floor
        wall.addQuad({-1, 0, -1}, {1, 0, -1}, {1, 2, -1}, {-1, 2, -1});  // +z
        writeObj(workDir() + "/mf_wall.obj", wall);
        MeshData light;
        light.addQuad({-0.3f, 1.5f, -0.3f}, {0.3f, 1.5f, -0.3f}, {0.3f, 1.5f, 0.3f},
                      {-0.3f, 1.5f, 0.3f});  // -y
        writeObj(workDir() + "/mf_light.obj", light);
        std::string body = meshXml("mf_floor.obj", bsdf) +
                           meshXml("mf_wall.obj", diffuseRGB({0.8f, 0.3f, 0.1f})) +
                           meshXml("mf_light.obj", diffuse(0), areaLight(8));
        std::string cam =
            cameraXml({0, 0.6f, 2.5f}, {0, 0.1f, -0.5f}, {0, 1, 0}, 40, 32, 32, 1e-4f, 100);
        return loadGenerated(tag, sceneXml("path_mis", 128, cam, body));
    };
    auto mirror = scene("mf_mirror", "    <bsdf type=\"mirror\"/>\n");
    auto rough =
        scene("mf_rough",
              "    <bsdf type=\"microfacet\"><float name=\"alpha\" value=\"1e-4\"/>"
              "<color name=\"kd\" value=\"0,0,0\"/><float name=\"intIOR\" value=\"10000\"/>"
              "<float name=\"extIOR\" value=\"1\"/></bsdf>\n");
    RenderResult a = render(*mirror, 51), b = render(*rough, 52);
    Comparison c = compareRenders(a.img, b.img);
    Row r;
    r.caseId = "6 microfacet alpha 1e-4 vs mirror";
    r.expected = fmt::format("mean {:.4f} (mirror)", c.meanA);
    r.measured = fmt::format("mean {:.4f}, max|z| {:.2f}", c.meanB, c.maxAbsZ);
    r.tolerance = fmt::format("|z| <= {:.2f} (16 blocks)", c.zCrit);
    r.invalid = a.invalid + b.invalid;
    r.pass = c.pass && r.invalid == 0;
    record(r);
    EXPECT_TRUE(r.pass) << r.measured;
}

// Case 6b: the Beckmann density of normals integrates to 1 against cos(theta_m)
// (midpoint rule in cos(theta) and phi, double accumulation of the float density).
TEST(Paths, BeckmannNormalisation) {
    for (float alpha : {1e-2f, 0.1f, 1.0f}) {
        const int nt = 200000;
        double sum = 0;
        // Midpoint rule in theta (dω = sin(theta) dtheta dphi; the density is isotropic),
        // 7.9e-6 rad steps against a peak alpha wide.
        for (int i = 0; i < nt; ++i) {
            double th = (i + 0.5) / nt * (M_PI / 2);
            Vector3f m(float(std::sin(th)), 0, float(std::cos(th)));
            sum +=
                warp::squareToBeckmannPdf(m, alpha) * std::sin(th) * (2 * M_PI) * (M_PI / 2) / nt;
        }
        Row r;
        r.caseId = fmt::format("6 ∫D cosθm dωm, alpha {}", fmtf(alpha));
        r.expected = "1";
        r.measured = fmt::format("{:.6f}", sum);
        double tol = 1e-3;
        r.tolerance = fmt::format("{:.0e}", tol);
        r.pass = std::abs(sum - 1) <= tol;
        record(r);
        EXPECT_TRUE(r.pass) << alpha << ": " << sum;
    }
}

// Case 6b (white furnace, BSDF level): with kd = 0 and F = 1 (intIOR 1e4) the albedo
// ∫ f cos dω is at most 1 (single scattering loses energy, never gains it), and the albedo
// estimated by sample() matches the quadrature of eval(): the sampling routine and the
// density agree, here at grazing incidence (cos 0.05, 0.001) and at alpha 1.
TEST(Paths, MicrofacetFurnaceAndConsistency) {
    PropertyList p;
    p.setFloat("alpha", 1.0f);
    p.setColor("kd", Color3f(0.0f));
    p.setFloat("intIOR", 1e4f);
    p.setFloat("extIOR", 1.0f);
    auto bsdf = std::static_pointer_cast<BSDF>(ObjectFactory::create("bsdf/microfacet", p));
    std::mt19937 rng(0x5eed0006);
    std::uniform_real_distribution<float> U(0, 1);
    for (float ci : {1.0f, 0.5f, 0.05f, 0.001f}) {
        Vector3f wi(std::sqrt(1 - ci * ci), 0, ci);
        // Quadrature of eval * cos over the hemisphere (u = cos theta_o, phi).
        const int nu = 800, np = 400;
        double quad = 0;
        for (int i = 0; i < nu; ++i)
            for (int j = 0; j < np; ++j) {
                double u = (i + 0.5) / nu, ph = 2 * M_PI * (j + 0.5) / np;
                double s = std::sqrt(1 - u * u);
                BSDFQueryRecord rec(
                    wi, Vector3f(float(s * std::cos(ph)), float(s * std::sin(ph)), float(u)),
                    Measure::SolidAngle);
                quad += bsdf->eval(rec).r * u * (2 * M_PI) / (double(nu) * np);
            }
        double m = 0, m2 = 0;
        const int n = 200000;
        uint64_t invalid = 0;
        for (int k = 0; k < n; ++k) {
            BSDFQueryRecord rec(wi);
            Color3f w = bsdf->sample(rec, Point2f(U(rng), U(rng)));
            if (!w.isValid()) {
                ++invalid;
                continue;
            }
            m += w.r;
            m2 += double(w.r) * w.r;
        }
        m /= n;
        double se = std::sqrt(std::max(0.0, m2 / n - m * m) / n);
        double zc = zCritical(kAlpha, 2);
        // Quadrature error: the grid is 800 x 400 on a smooth lobe (alpha 1); 2e-3 absolute.
        double tol = zc * se + 2e-3;
        Row r;
        r.caseId = fmt::format("6 microfacet alpha 1 furnace, cos {}", fmtf(ci));
        r.expected = fmt::format("albedo {:.4f} (quadrature) <= 1", quad);
        r.measured = fmt::format("{:.4f} (sampled, se {:.1e})", m, se);
        r.tolerance = fmt::format("±{:.1e}", tol);
        r.invalid = invalid;
        r.pass = std::abs(m - quad) <= tol && quad <= 1 + 2e-3 && invalid == 0;
        record(r);
        EXPECT_TRUE(r.pass) << r.caseId << " " << r.measured << " vs " << quad;
    }
}

// Case 6c: chi-square of sampling against pdf() at grazing incidence (cos 0.05 and 0.001)
// for the diffuse and four microfacet BSDFs, with the project's own Nori test file.
TEST(Paths, MicrofacetChi2Grazing) {
    Row r;
    r.caseId = "6 χ² at grazing (scenes/tests/chi2test-grazing.xml)";
    r.expected = "tessera test passes (Šidák level 1e-3 per case)";
    r.tolerance = "p >= level";
    std::string file = scenesDir() + "/tests/chi2test-grazing.xml";
    if (tesseraBinary().empty() || scenesDir().empty()) {
        r.measured = "no --tessera / --scenes given";
        record(r);
        FAIL() << r.measured;
    }
    int status = 0;
    std::string out = runCommand("\"" + tesseraBinary() + "\" test \"" + file + "\"", status);
    size_t passed = 0, failed = 0;
    for (size_t k = 0; (k = out.find("[pass]", k)) != std::string::npos; ++k) ++passed;
    for (size_t k = 0; (k = out.find("[FAIL]", k)) != std::string::npos; ++k) ++failed;
    r.measured = fmt::format("{} cases pass, {} fail, exit {}", passed, failed, status);
    r.pass = status == 0 && passed >= 10 && failed == 0;
    record(r);
    EXPECT_TRUE(r.pass) << out;
}

// Distribution of the path length N (segments, camera segment included) in a closed furnace
// whose every BSDF sample has weight `a` exactly (diffuse, cosine sampled) under the path
// tracers' roulette (integrators/montecarlo.h): from vertex rrDepth + 1 on, continue with
// q = min(t * eta^2, 0.99), t /= q, in the integrators' float arithmetic. With
// S_k = P(N >= k): E[N] = sum S_k and E[N^2] = sum (2k - 1) S_k.
struct LengthModel {
    double mean = 0, var = 0;
};
LengthModel pathLengthModel(float a, int maxDepth, int rrDepth) {
    double alive = 1, m1 = 0, m2 = 0;
    float t = 1;
    for (int depth = 1; depth <= maxDepth; ++depth) {
        m1 += alive;  // P(N >= depth): the path traces segment `depth`
        m2 += (2.0 * depth - 1) * alive;
        if (depth == maxDepth) break;
        if (depth - 1 >= rrDepth) {
            float q = std::min(t, 0.99f);
            alive *= double(q);
            t = t / q;
        }
        t *= a;
    }
    return {m1, m2 - m1 * m1};
}

// Case 9: furnace of albedo a with roulette and a depth cap of D bounces (maxDepth D + 1
// segments): L = sum_{k=0}^{D} a^k = 100 (1 - 0.99^(D+1)) at a = 0.99 and D + 1 at a = 1.
// The same samples also measure the mean path length: the closest-hit rays each Li call
// traces (Accel's ray counter; every segment of a path in a closed box is one),
// z-tested against pathLengthModel with the model's exact variance, i.e. the variance the
// length has if the integrator follows its roulette rule (the null hypothesis). A length is
// in [1, D + 1], so this variance is also at most D^2 / 4 (Popoviciu); the rows show the
// measured sample standard deviation next to the model's.
TEST(Paths, RouletteFurnaces) {
    uint64_t seed = 600;
    for (float a : {0.99f, 1.0f})
        for (int D : {10, 100})
            for (const char* integ : kPathTracers) {
                std::string tag = fmt::format("rr_{}_{}_{}", fmtf(a), D, integ);
                std::string integXml = fmt::format(
                    "<integrator type=\"{}\"><integer name=\"maxDepth\" "
                    "value=\"{}\"/></integrator>",
                    integ, D + 1);
                std::string xml = sceneXml(integXml, 1, cameraInside(), furnaceWalls(tag, a));
                auto scene = loadGenerated(tag, xml);
                uint64_t n = D > 50 ? 16000 : 20000;
                Estimate e = estimateLi(
                    *scene, Ray3f({0, 0, 0}, normalize(Vector3f(0.3f, 0.5f, -1))), n, seed++);
                double expected = a < 1 ? 100.0 * (1 - std::pow(0.99, D + 1)) : D + 1.0;
                // float(0.99) != 0.99: the expectation uses the albedo actually rendered.
                if (a < 1) expected = (1 - std::pow(double(a), D + 1)) / (1 - double(a));
                Row r = zRow(fmt::format("9 furnace a={} D={} {}", fmtf(a), D, integ), expected, e);
                record(r);
                EXPECT_TRUE(r.pass) << r.caseId << " " << r.measured;

                // The integrator's own start of the roulette (its default): the model is of
                // the rule, not of one setting of it.
                const auto* mc = dynamic_cast<const MonteCarloIntegrator*>(scene->integrator());
                ASSERT_NE(mc, nullptr) << integ;
                LengthModel lm = pathLengthModel(a, D + 1, mc->rrDepth());
                double se = std::sqrt(lm.var / double(n)), zc = zCritical(kAlpha);
                Row l;
                l.caseId = fmt::format("9 mean path length a={} D={} {}", fmtf(a), D, integ);
                l.expected = fmt::format("{:.3f} segments (roulette model, sd {:.2f})", lm.mean,
                                         std::sqrt(lm.var));
                l.measured = fmt::format("{:.3f} (traced rays / sample, sd {:.2f}, n {})",
                                         e.raysMean, std::sqrt(e.raysVar), n);
                l.tolerance = fmt::format("±{:.1e} ({:.2f} model se)", zc * se, zc);
                l.invalid = e.invalid;
                l.pass = std::abs(e.raysMean - lm.mean) <= zc * se && e.invalid == 0 &&
                         lm.var <= 0.25 * D * D;
                record(l);
                EXPECT_TRUE(l.pass) << l.caseId << " " << l.measured << " vs " << l.expected;
            }
}

}  // namespace
}  // namespace stab
