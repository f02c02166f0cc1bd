// Case 5 (dielectric, direct part) of the suite (docs/stability.md), and the mechanism "BSDF
// eval/pdf/sample at cos(theta) -> 0 return finite values (0 where they must)" for every registered
// BSDF.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "harness.h"
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/scene/proplist.h"

namespace stab {
namespace {

std::shared_ptr<BSDF> makeBSDF(const std::string& name, const PropertyList& p) {
    auto b = std::static_pointer_cast<BSDF>(ObjectFactory::create("bsdf/" + name, p));
    b->setIdentity(name, {});
    return b;
}

Vector3f dirAt(float cosTheta, float phi) {
    float s = std::sqrt(std::max(0.0f, 1 - cosTheta * cosTheta));
    return {s * std::cos(phi), s * std::sin(phi), cosTheta};
}

// Parameter sets worth stressing per plugin; any other plugin is tested with its defaults.
std::vector<std::pair<std::string, PropertyList>> variants(const std::string& name) {
    std::vector<std::pair<std::string, PropertyList>> v;
    v.push_back({"defaults", PropertyList()});
    auto add = [&](const std::string& label, auto setter) {
        PropertyList p;
        setter(p);
        v.push_back({label, p});
    };
    if (name == "diffuse")
        add("albedo 1", [](PropertyList& p) { p.setColor("albedo", Color3f(1)); });
    if (name == "dielectric") {
        add("eta 1", [](PropertyList& p) {
            p.setFloat("intIOR", 1.0f);
            p.setFloat("extIOR", 1.0f);
        });
        add("eta 1000", [](PropertyList& p) {
            p.setFloat("intIOR", 1000.0f);
            p.setFloat("extIOR", 1.0f);
        });
    }
    if (name == "microfacet") {
        for (float a : {1e-4f, 1e-2f, 1.0f})
            add(fmt::format("alpha {}", fmtf(a)), [a](PropertyList& p) { p.setFloat("alpha", a); });
        add("kd 0", [](PropertyList& p) { p.setColor("kd", Color3f(0)); });
    }
    return v;
}

bool finiteNonNeg(const Color3f& c) { return c.isValid(); }
bool finiteNonNeg(float f) { return std::isfinite(f) && f >= 0; }

TEST(Bsdf, GrazingBSDFsFinite) {
    const float cosines[] = {1,    0.5f,  1e-2f,  1e-4f,  1e-6f, 1e-8f, 1e-30f,
                             0.0f, -0.0f, -1e-8f, -1e-4f, -0.5f, -1};
    std::mt19937 rng(0x5eed0005);
    std::uniform_real_distribution<float> U(0, 1);
    auto bsdfs = ObjectFactory::names(ObjectType::BSDF);
    ASSERT_FALSE(bsdfs.empty());
    for (const std::string& name : bsdfs)
        for (auto& [label, props] : variants(name)) {
            auto bsdf = makeBSDF(name, props);
            const bool reflectOnly = name == "diffuse" || name == "microfacet";
            uint64_t bad = 0, checks = 0, mustBeZero = 0;
            std::string firstBad;
            auto fail = [&](const std::string& what) {
                if (bad++ == 0) firstBad = what;
            };
            for (float ci : cosines)
                for (int k = 0; k < 400; ++k) {
                    Vector3f wi = dirAt(ci, 2 * kPi * U(rng));
                    // Sampling.
                    BSDFQueryRecord rec(wi);
                    Color3f w = bsdf->sample(rec, Point2f(U(rng), U(rng)));
                    ++checks;
                    if (!finiteNonNeg(w)) fail(fmt::format("sample weight at cos {}", ci));
                    if (!w.isZero()) {
                        if (!rec.wo.isFinite() || std::abs(norm(rec.wo) - 1) > 1e-3f)
                            fail(fmt::format("sampled wo not unit at cos {}", ci));
                        if (!(std::isfinite(rec.eta) && rec.eta > 0))
                            fail(fmt::format("eta at cos {}", ci));
                        if (rec.measure == Measure::SolidAngle &&
                            (!finiteNonNeg(bsdf->pdf(rec)) || !finiteNonNeg(bsdf->eval(rec))))
                            fail(fmt::format("eval/pdf of a sample at cos {}", ci));
                    }
                    // Evaluation towards grazing and ordinary outgoing directions.
                    for (float co : cosines) {
                        BSDFQueryRecord e(wi, dirAt(co, 2 * kPi * U(rng)), Measure::SolidAngle);
                        Color3f f = bsdf->eval(e);
                        float pdf = bsdf->pdf(e);
                        ++checks;
                        if (!finiteNonNeg(f) || !finiteNonNeg(pdf))
                            fail(fmt::format("eval/pdf at cos {} -> {}", ci, co));
                        // Smooth lobes of these plugins only reflect: nothing may leave
                        // below the surface (or exactly in it) when light arrives from above.
                        if (reflectOnly && ci > 0 && co <= 0 && (!f.isZero() || pdf != 0)) {
                            ++mustBeZero;
                            fail(fmt::format("reflect-only lobe nonzero at cos {} -> {}", ci, co));
                        }
                        BSDFQueryRecord d(wi, e.wo, Measure::Discrete);
                        if (!bsdf->eval(d).isZero() || bsdf->pdf(d) != 0) {
                            ++mustBeZero;
                            fail("eval/pdf nonzero for a discrete query");
                        }
                    }
                }
            Row r;
            r.caseId = fmt::format("grazing {} ({})", name, label);
            r.expected = "finite, >= 0; 0 where required";
            r.measured = bad ? fmt::format("{} bad of {} ({})", bad, checks, firstBad)
                             : fmt::format("0 bad of {}", checks);
            r.tolerance = "0";
            r.invalid = bad;
            r.pass = bad == 0;
            record(r);
            EXPECT_EQ(bad, 0u) << name << " " << label << ": " << firstBad;
        }
}

// Independent Fresnel reflectance in double precision (eta = n_t / n_i).
double fresnel(double cosI, double eta) {
    double s2 = (1 - cosI * cosI) / (eta * eta);
    if (s2 >= 1) return 1;
    double cosT = std::sqrt(1 - s2);
    double rs = (cosI - eta * cosT) / (cosI + eta * cosT);
    double rp = (eta * cosI - cosT) / (eta * cosI + cosT);
    return 0.5 * (rs * rs + rp * rp);
}

TEST(Bsdf, DielectricTIR) {
    const float ior = 1.5f;  // critical angle asin(1/1.5) = 41.81 degrees
    PropertyList p;
    p.setFloat("intIOR", ior);
    p.setFloat("extIOR", 1.0f);
    auto glass = makeBSDF("dielectric", p);
    std::mt19937 rng(0x5eed0006);
    std::uniform_real_distribution<float> U(0, 1);
    const int n = 20000;
    for (float deg : {30.0f, 42.0f, 60.0f, 89.0f}) {
        uint64_t refl = 0, wrongWeight = 0, invalid = 0;
        for (int k = 0; k < n; ++k) {
            float th = degToRad(deg), ph = 2 * kPi * U(rng);
            // From inside the glass: below the surface in the local frame.
            Vector3f wi(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), -std::cos(th));
            BSDFQueryRecord rec(wi);
            Color3f w = glass->sample(rec, Point2f(U(rng), U(rng)));
            if (!w.isValid()) ++invalid;
            bool isRefl = rec.wo.z < 0;
            if (isRefl) {
                ++refl;
                Vector3f expect(-wi.x, -wi.y, wi.z);
                if (w.r != 1 || w.g != 1 || w.b != 1 || norm(rec.wo - expect) > 1e-6f)
                    ++wrongWeight;
            }
        }
        double R = fresnel(std::cos(degToRad(deg)), 1.0 / ior);  // from inside: eta = 1/1.5
        double frac = double(refl) / n;
        double se = std::sqrt(std::max(R * (1 - R), 1e-12) / n);
        double z = std::abs(frac - R) / se;
        double zc = zCritical(kAlpha);
        Row r;
        r.caseId = fmt::format("5 dielectric from inside {}°", fmtf(deg));
        r.expected =
            R == 1 ? "reflection only, weight 1" : fmt::format("reflect {:.4f}, weight 1", R);
        r.measured = fmt::format("reflect {:.4f}, {} wrong weight/dir", frac, wrongWeight);
        r.tolerance = R == 1 ? "exact" : fmt::format("z <= {:.2f} (binomial)", zc);
        r.invalid = invalid;
        r.pass = (R == 1 ? refl == uint64_t(n) : z <= zc) && wrongWeight == 0 && invalid == 0;
        record(r);
        EXPECT_TRUE(r.pass) << deg << ": " << r.measured;
    }
    // Index-matched: light goes straight through, weight 1, at every angle.
    PropertyList q;
    q.setFloat("intIOR", 1.0f);
    q.setFloat("extIOR", 1.0f);
    auto same = makeBSDF("dielectric", q);
    // The refracted cosine comes from sqrt(1 - eta^2 (1 - cos^2)), whose cancellation near
    // grazing costs up to sqrt(2^-24) = 2.4e-4 in the direction: the tolerance is 5e-4.
    uint64_t wrong = 0;
    double maxErr = 0;
    for (int k = 0; k < n; ++k) {
        float c = 2 * U(rng) - 1;
        if (k % 4 == 0) c = (k % 8 ? 1 : -1) * float(std::pow(10.0, -8 * U(rng)));  // grazing
        Vector3f wi = dirAt(c, 2 * kPi * U(rng));
        BSDFQueryRecord rec(wi);
        Color3f w = same->sample(rec, Point2f(U(rng), U(rng)));
        double err = norm(rec.wo + wi);
        maxErr = std::max(maxErr, err);
        if (std::abs(w.r - 1) > 1e-6f || !(err <= 5e-4)) ++wrong;
    }
    Row r;
    r.caseId = "5 dielectric eta = 1 (BSDF)";
    r.expected = "wo = -wi, weight 1";
    r.measured = fmt::format("{} wrong of {}, max |wo + wi| {:.1e}", wrong, n, maxErr);
    r.tolerance = "5e-4";
    r.pass = wrong == 0;
    record(r);
    EXPECT_EQ(wrong, 0u);
}

}  // namespace
}  // namespace stab
