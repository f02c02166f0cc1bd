/* Plugin `microfacet` (bsdf): Nori's rough plastic-like model, a diffuse base under a rough
 * dielectric coating (Cook-Torrance with a Beckmann distribution).
 *
 * Parameters:
 *   float alpha   Beckmann roughness (default 0.1)
 *   float intIOR  interior index of refraction (default 1.5046, BK7 glass)
 *   float extIOR  exterior index of refraction (default 1.000277, air)
 *   color kd      diffuse albedo (default 0.5); the specular weight is ks = 1 - max(kd)
 *
 * f(wi, wo) = kd/pi + ks D(wh) F(wh.wi) G(wi, wo, wh) / (4 cos(theta_i) cos(theta_o) cos(theta_h))
 * with D(wh) the Beckmann density of half vectors (D cos(theta_h), as warp::squareToBeckmannPdf),
 * G the product of two Smith G1 terms (Walter et al.'s rational approximation) and F the
 * unpolarised dielectric Fresnel term. Sampling picks the specular lobe with probability ks
 * (Beckmann half vector, Jacobian 1/(4 wh.wo)) and the diffuse lobe otherwise (cosine
 * hemisphere), so pdf() is the ks : 1-ks mixture of both densities. Reflection only.
 */
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/bsdfs/fresnel.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/warp.h"

namespace tessera {

class Microfacet final : public BatchedBSDF<Microfacet> {
public:
    explicit Microfacet(const PropertyList& p) {
        alpha_ = p.getFloat("alpha", 0.1f);
        intIOR_ = p.getFloat("intIOR", 1.5046f);
        extIOR_ = p.getFloat("extIOR", 1.000277f);
        kd_ = p.getColor("kd", Color3f(0.5f));
        if (!(alpha_ > 0) || !std::isfinite(alpha_)) p.fail("alpha", "must be positive");
        if (!(intIOR_ > 0)) p.fail("intIOR", "must be positive");
        if (!(extIOR_ > 0)) p.fail("extIOR", "must be positive");
        if (!kd_.isValid() || kd_.maxCoeff() > 1) p.fail("kd", "must lie in [0, 1]");
        ks_ = 1.0f - kd_.maxCoeff();
    }

    Color3f eval(const BSDFQueryRecord& r) const override {
        float ci = Frame::cosTheta(r.wi), co = Frame::cosTheta(r.wo);
        if (r.measure != Measure::SolidAngle || ci <= 0 || co <= 0) return Color3f(0.0f);
        Color3f f = kd_ * kInvPi;
        if (ks_ > 0) {
            Vector3f wh = normalize(r.wi + r.wo);
            float D = warp::squareToBeckmannPdf(wh, alpha_);
            float F = fresnelDielectric(dot(wh, r.wi), extIOR_, intIOR_);
            float G = smithG1(r.wi, wh) * smithG1(r.wo, wh);
            float spec = ks_ * D * F * G / (4.0f * ci * co * Frame::cosTheta(wh));
            if (std::isfinite(spec)) f += Color3f(spec);
        }
        return f;
    }

    float pdf(const BSDFQueryRecord& r) const override {
        float ci = Frame::cosTheta(r.wi), co = Frame::cosTheta(r.wo);
        if (r.measure != Measure::SolidAngle || ci <= 0 || co <= 0) return 0.0f;
        float p = (1.0f - ks_) * co * kInvPi;
        if (ks_ > 0) {
            Vector3f wh = normalize(r.wi + r.wo);
            float hwo = dot(wh, r.wo);
            // wi and wo both above the surface: wh.wo = cos of half the angle between them > 0.
            if (hwo > 0) p += ks_ * warp::squareToBeckmannPdf(wh, alpha_) / (4.0f * hwo);
        }
        return p;
    }

    Color3f sample(BSDFQueryRecord& r, const Point2f& s) const override {
        if (Frame::cosTheta(r.wi) <= 0) return Color3f(0.0f);
        r.measure = Measure::SolidAngle;
        r.eta = 1.0f;
        if (s.x < ks_) {
            // Reuse the lobe-selection number, rescaled to [0, 1).
            Point2f u(std::min(s.x / ks_, 0x1.fffffep-1f), s.y);
            Vector3f wh = warp::squareToBeckmann(u, alpha_);
            r.wo = 2.0f * dot(wh, r.wi) * wh - r.wi;
        } else {
            Point2f u(std::min((s.x - ks_) / (1.0f - ks_), 0x1.fffffep-1f), s.y);
            r.wo = warp::squareToCosineHemisphere(u);
        }
        // Reflections of wi about a steep half vector can point below the surface: those
        // samples carry no energy (pdf() assigns them no density either).
        if (Frame::cosTheta(r.wo) <= 0) return Color3f(0.0f);
        float p = pdf(r);
        if (!(p > 0) || !std::isfinite(p)) return Color3f(0.0f);
        return eval(r) * (Frame::cosTheta(r.wo) / p);
    }

    bool hasSmoothComponent() const override { return true; }
    std::string toString() const override {
        return "microfacet(alpha=" + std::to_string(alpha_) + ", kd=" + tessera::toString(kd_) +
               ")";
    }

private:
    // Smith's shadowing-masking for Beckmann, rational approximation (Walter et al. 2007).
    float smithG1(const Vector3f& v, const Vector3f& m) const {
        float tanTheta = std::sqrt(Frame::tanTheta2(v));
        if (tanTheta == 0.0f) return 1.0f;
        // The microfacet must be visible from v (same side as the macro surface).
        if (dot(m, v) * Frame::cosTheta(v) <= 0) return 0.0f;
        float b = 1.0f / (alpha_ * tanTheta);
        if (b >= 1.6f) return 1.0f;
        float b2 = b * b;
        return (3.535f * b + 2.181f * b2) / (1.0f + 2.276f * b + 2.577f * b2);
    }

    float alpha_, intIOR_, extIOR_, ks_;
    Color3f kd_;
};

TESSERA_REGISTER_CLASS(Microfacet, "microfacet");

}  // namespace tessera
