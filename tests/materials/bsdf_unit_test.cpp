// Closed-form checks of the discrete lobes (mirror, dielectric) against the Fresnel equations,
// the microfacet model's eval/pdf/sample consistency, and the statistics behind `tessera test`.
#include <gtest/gtest.h>

#include <cmath>

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/bsdfs/fresnel.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/nori_tests/hypothesis.h"
#include "tessera/render/scene/object.h"

namespace tessera {
namespace {

std::shared_ptr<BSDF> makeBSDF(const std::string& name, const PropertyList& p = {}) {
    return std::static_pointer_cast<BSDF>(ObjectFactory::create("bsdf/" + name, p));
}

std::shared_ptr<BSDF> dielectric(float intIOR, float extIOR) {
    PropertyList p;
    p.setFloat("intIOR", intIOR);
    p.setFloat("extIOR", extIOR);
    return makeBSDF("dielectric", p);
}

Vector3f dirAt(float thetaDeg) {
    float t = degToRad(thetaDeg);
    return {std::sin(t), 0.0f, std::cos(t)};
}

// Share of reflections over a uniform grid of lobe-selection numbers; with N points the
// share is exact up to 1/N.
double reflectionShare(const BSDF& b, const Vector3f& wi, int n = 100000) {
    int refl = 0;
    for (int i = 0; i < n; ++i) {
        BSDFQueryRecord r(wi);
        Color3f w = b.sample(r, Point2f((float(i) + 0.5f) / float(n), 0.5f));
        EXPECT_FALSE(w.isZero());
        EXPECT_EQ(r.measure, Measure::Discrete);
        if (Frame::cosTheta(r.wo) * Frame::cosTheta(wi) > 0) ++refl;
    }
    return double(refl) / n;
}

TEST(Fresnel, ClosedFormValues) {
    EXPECT_NEAR(fresnelDielectric(1.0f, 1.0f, 1.5f), 0.04f, 1e-6f);
    EXPECT_NEAR(fresnelDielectric(std::cos(degToRad(80.0f)), 1.0f, 1.5f), 0.3877f, 1e-4f);
    // From inside beyond the critical angle asin(1/1.5) = 41.81 degrees.
    EXPECT_EQ(fresnelDielectric(-std::cos(degToRad(45.0f)), 1.0f, 1.5f), 1.0f);
    EXPECT_LT(fresnelDielectric(-std::cos(degToRad(40.0f)), 1.0f, 1.5f), 1.0f);
    // Symmetric at normal incidence, zero without an interface.
    EXPECT_NEAR(fresnelDielectric(-1.0f, 1.0f, 1.5f), 0.04f, 1e-6f);
    EXPECT_EQ(fresnelDielectric(0.3f, 1.2f, 1.2f), 0.0f);
}

TEST(Dielectric, NormalIncidenceFromOutside) {
    auto b = dielectric(1.5f, 1.0f);
    Vector3f wi(0, 0, 1);
    EXPECT_NEAR(reflectionShare(*b, wi), 0.04, 1e-4);
    BSDFQueryRecord r(wi);
    Color3f w = b->sample(r, Point2f(0.03f, 0.5f));
    EXPECT_FLOAT_EQ(w.r, 1.0f);
    EXPECT_FLOAT_EQ(r.wo.z, 1.0f);
    EXPECT_FLOAT_EQ(r.eta, 1.0f);
    BSDFQueryRecord t(wi);
    w = b->sample(t, Point2f(0.05f, 0.5f));
    EXPECT_NEAR(t.wo.z, -1.0f, 1e-6f);
    EXPECT_NEAR(w.g, 1.0f / (1.5f * 1.5f), 1e-6f);  // radiance scaling 1/eta^2
    EXPECT_NEAR(t.eta, 1.5f, 1e-6f);                // relative IOR for Russian roulette
    EXPECT_EQ(b->eval(BSDFQueryRecord(wi, t.wo, Measure::SolidAngle)).r, 0.0f);
    EXPECT_EQ(b->pdf(BSDFQueryRecord(wi, t.wo, Measure::SolidAngle)), 0.0f);
}

TEST(Dielectric, EightyDegreesFromOutside) {
    auto b = dielectric(1.5f, 1.0f);
    Vector3f wi = dirAt(80.0f);
    EXPECT_NEAR(reflectionShare(*b, wi), 0.3877, 1e-3);
    BSDFQueryRecord r(wi);
    b->sample(r, Point2f(0.1f, 0.5f));
    EXPECT_NEAR(r.wo.x, -wi.x, 1e-6f);
    EXPECT_NEAR(r.wo.z, wi.z, 1e-6f);
    BSDFQueryRecord t(wi);
    Color3f w = b->sample(t, Point2f(0.9f, 0.5f));
    // Snell: sin(theta_t) = sin(80 deg) / 1.5, on the far side of the normal.
    EXPECT_NEAR(t.wo.x, -std::sin(degToRad(80.0f)) / 1.5f, 1e-5f);
    EXPECT_LT(t.wo.z, 0.0f);
    EXPECT_NEAR(norm(t.wo), 1.0f, 1e-5f);
    EXPECT_NEAR(w.b, 1.0f / 2.25f, 1e-6f);
}

TEST(Dielectric, InsideBeyondCriticalAngleReflectsEverything) {
    auto b = dielectric(1.5f, 1.0f);
    Vector3f wi = dirAt(180.0f - 60.0f);  // 60 degrees from the inward normal
    EXPECT_EQ(reflectionShare(*b, wi), 1.0);
    BSDFQueryRecord r(wi);
    Color3f w = b->sample(r, Point2f(0.999f, 0.5f));
    EXPECT_FLOAT_EQ(w.r, 1.0f);
    EXPECT_NEAR(r.wo.z, wi.z, 1e-6f);
    EXPECT_NEAR(r.wo.x, -wi.x, 1e-6f);
    EXPECT_FLOAT_EQ(r.eta, 1.0f);
}

TEST(Dielectric, InsideBelowCriticalAngle) {
    auto b = dielectric(1.5f, 1.0f);
    Vector3f wi = dirAt(180.0f - 30.0f);
    double F = fresnelDielectric(wi.z, 1.0f, 1.5f);
    EXPECT_GT(F, 0.0);
    EXPECT_LT(F, 0.2);
    EXPECT_NEAR(reflectionShare(*b, wi), F, 1e-4);
    BSDFQueryRecord t(wi);
    Color3f w = b->sample(t, Point2f(0.999f, 0.5f));
    EXPECT_GT(t.wo.z, 0.0f);                   // leaves the medium
    EXPECT_NEAR(t.wo.x, -1.5f * wi.x, 1e-5f);  // sin(theta_t) = 1.5 sin(30 deg)
    EXPECT_NEAR(w.r, 2.25f, 1e-5f);            // radiance grows leaving glass
    EXPECT_NEAR(t.eta, 1.0f / 1.5f, 1e-6f);
}

TEST(Dielectric, IndexOneIsPureTransmission) {
    auto b = dielectric(1.0f, 1.0f);
    for (float deg : {0.0f, 45.0f, 89.0f, 135.0f}) {
        Vector3f wi = dirAt(deg);
        EXPECT_EQ(reflectionShare(*b, wi, 1000), 0.0) << deg;
        BSDFQueryRecord r(wi);
        Color3f w = b->sample(r, Point2f(0.0f, 0.5f));
        EXPECT_FLOAT_EQ(w.r, 1.0f);
        EXPECT_NEAR(r.wo.x, -wi.x, 1e-6f);
        EXPECT_NEAR(r.wo.z, -wi.z, 1e-6f);
    }
}

TEST(Mirror, ReflectsWithWeightOne) {
    auto b = makeBSDF("mirror");
    Vector3f wi = normalize(Vector3f(0.3f, -0.4f, 0.5f));
    BSDFQueryRecord r(wi);
    Color3f w = b->sample(r, Point2f(0.7f, 0.2f));
    EXPECT_EQ(r.measure, Measure::Discrete);
    EXPECT_FLOAT_EQ(w.g, 1.0f);
    EXPECT_FLOAT_EQ(r.wo.x, -wi.x);
    EXPECT_FLOAT_EQ(r.wo.y, -wi.y);
    EXPECT_FLOAT_EQ(r.wo.z, wi.z);
    EXPECT_EQ(b->pdf(BSDFQueryRecord(wi, r.wo, Measure::SolidAngle)), 0.0f);
    BSDFQueryRecord below(Vector3f(0, 0, -1));
    EXPECT_TRUE(b->sample(below, Point2f(0.5f, 0.5f)).isZero());
}

std::shared_ptr<BSDF> microfacet(float alpha, float kd, float intIOR = 1.5046f) {
    PropertyList p;
    p.setFloat("alpha", alpha);
    p.setColor("kd", Color3f(kd));
    p.setFloat("intIOR", intIOR);
    return makeBSDF("microfacet", p);
}

TEST(Microfacet, SampleWeightIsEvalCosOverPdf) {
    for (float alpha : {0.01f, 0.1f, 0.5f, 1.0f})
        for (float kd : {0.0f, 0.3f, 1.0f}) {
            auto b = microfacet(alpha, kd);
            for (float deg : {0.0f, 30.0f, 60.0f, 87.13f, 89.94f}) {
                Vector3f wi = dirAt(deg);
                int nonzero = 0;
                for (int k = 0; k < 2000; ++k) {
                    uint64_t key = hashKey(7, uint32_t(deg), uint32_t(alpha * 100), k);
                    Point2f s(sampleDimension(key, 0), sampleDimension(key, 1));
                    BSDFQueryRecord r(wi);
                    Color3f w = b->sample(r, s);
                    if (w.isZero()) continue;
                    ++nonzero;
                    ASSERT_EQ(r.measure, Measure::SolidAngle);
                    ASSERT_GT(r.wo.z, 0.0f);
                    float pdf = b->pdf(r);
                    ASSERT_GT(pdf, 0.0f);
                    Color3f f = b->eval(r);
                    float expect = f.r * r.wo.z / pdf;
                    ASSERT_NEAR(w.r, expect, 1e-4f * std::max(1.0f, expect))
                        << "alpha " << alpha << " kd " << kd << " at " << deg;
                    // Reciprocity: f(wi, wo) = f(wo, wi).
                    Color3f fr = b->eval(BSDFQueryRecord(r.wo, wi, Measure::SolidAngle));
                    ASSERT_NEAR(fr.r, f.r, 1e-3f * std::max(1.0f, f.r));
                    // Each weight is at most about 1 except for the G/F deviations at grazing.
                    ASSERT_TRUE(std::isfinite(w.r));
                }
                EXPECT_GT(nonzero, 0) << "alpha " << alpha << " at " << deg;
            }
        }
}

TEST(Microfacet, DiffuseOnlyIsLambertian) {
    auto b = microfacet(0.3f, 1.0f);  // ks = 1 - max(kd) = 0
    BSDFQueryRecord r(dirAt(40.0f), dirAt(-20.0f), Measure::SolidAngle);
    EXPECT_NEAR(b->eval(r).r, kInvPi, 1e-6f);
    EXPECT_NEAR(b->pdf(r), std::cos(degToRad(20.0f)) * kInvPi, 1e-6f);
    BSDFQueryRecord below(dirAt(40.0f), dirAt(100.0f), Measure::SolidAngle);
    EXPECT_EQ(b->eval(below).r, 0.0f);
    EXPECT_EQ(b->pdf(below), 0.0f);
}

TEST(Microfacet, PdfIntegratesToAtMostOne) {
    // The specular lobe can send mass below the horizon (refused samples), so the integral
    // over the hemisphere lies between 1 - ks and 1; at normal incidence and low roughness
    // nearly nothing is lost.
    for (float alpha : {0.1f, 0.5f, 1.0f}) {
        auto b = microfacet(alpha, 0.2f);
        for (float deg : {0.0f, 45.0f, 85.0f}) {
            Vector3f wi = dirAt(deg);
            double I = hypothesis::adaptiveSimpson2D(
                [&](double c, double phi) {
                    double s = std::sqrt(std::max(0.0, 1 - c * c));
                    Vector3f wo(float(s * std::cos(phi)), float(s * std::sin(phi)), float(c));
                    return double(b->pdf(BSDFQueryRecord(wi, wo, Measure::SolidAngle)));
                },
                0.0, 0.0, 1.0, 2 * M_PI, 1e-7);
            EXPECT_LE(I, 1.0 + 1e-3) << alpha << " " << deg;
            EXPECT_GE(I, 0.2 - 1e-3) << alpha << " " << deg;
            if (deg == 0.0f && alpha == 0.1f) EXPECT_NEAR(I, 1.0, 2e-3);
        }
    }
}

TEST(Hypothesis, DistributionTails) {
    // Tabulated quantiles: t(0.975; 10) = 2.228139, chi2(0.95; 10) = 18.307038.
    EXPECT_NEAR(hypothesis::studentTComplementCdf(2.228139, 10), 0.025, 1e-6);
    EXPECT_NEAR(hypothesis::chi2ComplementCdf(18.307038, 10), 0.05, 1e-6);
    EXPECT_NEAR(hypothesis::chi2ComplementCdf(2.0, 2), std::exp(-1.0), 1e-12);
    EXPECT_NEAR(hypothesis::sidak(0.01, 1), 0.01, 1e-15);
    EXPECT_NEAR(hypothesis::sidak(0.01, 10), 1 - std::pow(0.99, 0.1), 1e-15);
}

TEST(Hypothesis, TTestAcceptsAndRejects) {
    EXPECT_TRUE(hypothesis::studentsTTest(1.001, 0.01, 1.0, 10000, 0.01, 1).passed);  // t = 1
    EXPECT_FALSE(hypothesis::studentsTTest(1.01, 0.01, 1.0, 10000, 0.01, 1).passed);  // t = 10
}

TEST(Hypothesis, ChiSquarePoolsAndRejects) {
    std::vector<double> exp = {100, 100, 100, 100, 2, 2, 2}, ok = {95, 108, 97, 104, 3, 1, 2};
    auto r = hypothesis::chi2Test(ok, exp, 406, 5, 0.01, 1);
    EXPECT_TRUE(r.passed) << r.message;
    EXPECT_EQ(r.dof, 4);  // 4 cells + 1 pooled cell - 1
    std::vector<double> bad = {150, 50, 100, 100, 2, 2, 2};
    EXPECT_FALSE(hypothesis::chi2Test(bad, exp, 406, 5, 0.01, 1).passed);
    // Observations where nothing is expected reject outright.
    std::vector<double> exp0 = {100, 100, 0}, obs0 = {95, 95, 10};
    EXPECT_FALSE(hypothesis::chi2Test(obs0, exp0, 200, 5, 0.01, 1).passed);
}

TEST(Hypothesis, AdaptiveSimpsonFindsNarrowPeaks) {
    // A Gaussian bump of width 0.005 away from every initial node integrates to its mass.
    const double s = 0.005, x0 = 0.3137, y0 = 0.0712;
    double I = hypothesis::adaptiveSimpson2D(
        [&](double x, double y) {
            return std::exp(-((x - x0) * (x - x0) + (y - y0) * (y - y0)) / (2 * s * s)) /
                   (2 * M_PI * s * s);
        },
        0.0, 0.0, 1.0, 0.2, 1e-8);
    EXPECT_NEAR(I, 1.0, 1e-4);
}

}  // namespace
}  // namespace tessera
