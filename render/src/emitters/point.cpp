/* Plugin `point` (emitter): isotropic point light.
 *
 * Parameters:
 *   point position  location (default 0, 0, 0)
 *   color power     emitted power in W; intensity = power / 4π (default 1)
 */
#include "tessera/render/emitters/emitter.h"

namespace tessera {

class PointLight final : public Emitter {
public:
    explicit PointLight(const PropertyList& p) {
        position_ = p.getPoint("position", Point3f(0, 0, 0));
        power_ = p.getColor("power", Color3f(1.0f));
        if (!power_.isValid()) p.fail("power", "must be finite and non-negative");
    }
    Color3f sample(EmitterQueryRecord& rec, const Point2f&) const override {
        Point3f ref = rec.ref;
        rec = EmitterQueryRecord(ref, position_, Normal3f(0, 0, 0));
        rec.pdf = 1.0f;  // discrete
        if (!(rec.dist > 0)) return Color3f(0.0f);
        float inv = 1.0f / (rec.dist * rec.dist);
        if (!std::isfinite(inv)) return Color3f(0.0f);
        return power_ * (kInvFourPi * inv);
    }
    Color3f eval(const EmitterQueryRecord&) const override { return Color3f(0.0f); }
    float pdf(const EmitterQueryRecord&) const override { return 0.0f; }
    bool isDelta() const override { return true; }
    Color3f power() const override { return power_; }

private:
    Point3f position_;
    Color3f power_;
};

TESSERA_REGISTER_CLASS(PointLight, "point");

}  // namespace tessera
