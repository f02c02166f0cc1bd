/* Plugin `simple` (integrator): one point light given by the integrator itself, lighting
 * white diffuse surfaces: L = Φ/(4π²) · max(0, cos θ) / d² · V.
 *
 * Parameters:
 *   point position  light position (required)
 *   color energy    light power Φ (required)
 */
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

class SimpleIntegrator final : public Integrator {
public:
    explicit SimpleIntegrator(const PropertyList& p) {
        position_ = p.getPoint("position");
        energy_ = p.getColor("energy");
    }
    Color3f Li(const Scene& scene, Sampler&, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return Color3f(0.0f);
        Vector3f d = position_ - its.p;
        float dist2 = squaredNorm(d);
        if (!(dist2 > 0)) return Color3f(0.0f);
        Vector3f wi = d / std::sqrt(dist2);
        float cosTheta = dot(its.shFrame.n, wi);
        if (cosTheta <= 0) return Color3f(0.0f);
        if (scene.rayOccluded(spawnRayTo(its, position_))) return Color3f(0.0f);
        return energy_ * (cosTheta / (4 * kPi * kPi * dist2));
    }
    IntegratorNeeds needs() const override { return {.bsdfs = false, .emitters = false}; }

private:
    Point3f position_;
    Color3f energy_;
};

TESSERA_REGISTER_CLASS(SimpleIntegrator, "simple");

}  // namespace tessera
