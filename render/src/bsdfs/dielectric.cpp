/* Plugin `dielectric` (bsdf): smooth interface between two dielectrics (glass, water).
 *
 * Parameters:
 *   float intIOR  interior index of refraction (default 1.5046, BK7 glass)
 *   float extIOR  exterior index of refraction (default 1.000277, air)
 *
 * Chooses reflection or refraction with the exact unpolarised Fresnel term, so both weights
 * are 1 apart from the 1/η² radiance scaling on refraction. Beyond the critical angle all
 * light reflects (weight 1). With intIOR = extIOR light passes straight through.
 */
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/bsdfs/fresnel.h"
#include "tessera/render/core/frame.h"

namespace tessera {

class Dielectric final : public BatchedBSDF<Dielectric> {
public:
    explicit Dielectric(const PropertyList& p) {
        intIOR_ = p.getFloat("intIOR", 1.5046f);
        extIOR_ = p.getFloat("extIOR", 1.000277f);
        if (!(intIOR_ > 0)) p.fail("intIOR", "must be positive");
        if (!(extIOR_ > 0)) p.fail("extIOR", "must be positive");
    }
    Color3f eval(const BSDFQueryRecord&) const override { return Color3f(0.0f); }
    float pdf(const BSDFQueryRecord&) const override { return 0.0f; }

    Color3f sample(BSDFQueryRecord& r, const Point2f& s) const override {
        r.measure = Measure::Discrete;
        float cosI = Frame::cosTheta(r.wi);
        float F = fresnelDielectric(cosI, extIOR_, intIOR_);
        if (s.x < F) {
            r.wo = Vector3f(-r.wi.x, -r.wi.y, r.wi.z);
            r.eta = 1.0f;
            return Color3f(1.0f);
        }
        // Refraction; eta = eta_incident / eta_transmitted.
        bool entering = cosI > 0;
        float etaI = entering ? extIOR_ : intIOR_;
        float etaT = entering ? intIOR_ : extIOR_;
        float eta = etaI / etaT;
        float sin2T = eta * eta * std::max(0.0f, 1 - cosI * cosI);
        float cosT = std::sqrt(std::max(0.0f, 1 - sin2T));
        if (entering) cosT = -cosT;
        r.wo = Vector3f(-eta * r.wi.x, -eta * r.wi.y, cosT);
        r.eta = etaT / etaI;
        // Radiance is compressed into the smaller solid angle of the denser medium.
        return Color3f(eta * eta);
    }

private:
    float intIOR_, extIOR_;
};

TESSERA_REGISTER_CLASS(Dielectric, "dielectric");

}  // namespace tessera
