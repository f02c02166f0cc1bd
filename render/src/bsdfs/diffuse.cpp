/* Plugin `diffuse` (bsdf): ideal Lambertian reflector.
 *
 * Parameters:
 *   color albedo  reflectance in [0, 1] (default 0.5)
 *
 * Importance sampled with a cosine-weighted hemisphere, so the sample weight is the albedo.
 */
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/warp.h"

namespace tessera {

class Diffuse final : public BatchedBSDF<Diffuse> {
public:
    explicit Diffuse(const PropertyList& p) {
        albedo_ = p.getColor("albedo", Color3f(0.5f));
        // A negative albedo makes negative radiance that the error estimate and the tone
        // mapping cannot recover from; NaN never parses, but a plugin may be built from code.
        if (!albedo_.isValid()) p.fail("albedo", "must be finite and non-negative");
    }

    Color3f eval(const BSDFQueryRecord& r) const override {
        if (r.measure != Measure::SolidAngle || Frame::cosTheta(r.wi) <= 0 ||
            Frame::cosTheta(r.wo) <= 0)
            return Color3f(0.0f);
        return albedo_ * kInvPi;
    }
    float pdf(const BSDFQueryRecord& r) const override {
        if (r.measure != Measure::SolidAngle || Frame::cosTheta(r.wi) <= 0 ||
            Frame::cosTheta(r.wo) <= 0)
            return 0.0f;
        return kInvPi * Frame::cosTheta(r.wo);
    }
    Color3f sample(BSDFQueryRecord& r, const Point2f& s) const override {
        if (Frame::cosTheta(r.wi) <= 0) return Color3f(0.0f);
        r.measure = Measure::SolidAngle;
        r.wo = warp::squareToCosineHemisphere(s);
        r.eta = 1.0f;
        // A direction exactly in the tangent plane has zero density: refuse it rather than
        // return albedo with an infinite 1/pdf hidden behind it.
        if (Frame::cosTheta(r.wo) <= 0) return Color3f(0.0f);
        return albedo_;
    }
    bool hasSmoothComponent() const override { return true; }
    std::string toString() const override {
        return "diffuse(albedo=" + tessera::toString(albedo_) + ")";
    }

private:
    Color3f albedo_;
};

TESSERA_REGISTER_CLASS(Diffuse, "diffuse");

}  // namespace tessera
