/* Plugin `mirror` (bsdf): ideal specular reflector, weight 1, discrete. No parameters. */
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/frame.h"

namespace tessera {

class Mirror final : public BatchedBSDF<Mirror> {
public:
    explicit Mirror(const PropertyList&) {}
    Color3f eval(const BSDFQueryRecord&) const override { return Color3f(0.0f); }
    float pdf(const BSDFQueryRecord&) const override { return 0.0f; }
    Color3f sample(BSDFQueryRecord& r, const Point2f&) const override {
        if (Frame::cosTheta(r.wi) <= 0) return Color3f(0.0f);
        r.wo = Vector3f(-r.wi.x, -r.wi.y, r.wi.z);
        r.measure = Measure::Discrete;
        r.eta = 1.0f;
        return Color3f(1.0f);
    }
};

TESSERA_REGISTER_CLASS(Mirror, "mirror");

}  // namespace tessera
