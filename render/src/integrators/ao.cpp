/* Plugin `ao` (integrator): ambient occlusion with cosine-weighted directions and unbounded
 * visibility rays: the estimate of (1/π) ∫ V(ω) cos θ dω over the hemisphere facing the
 * camera. No parameters.
 */
#include "tessera/render/core/warp.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

class AOIntegrator final : public Integrator {
public:
    explicit AOIntegrator(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return Color3f(0.0f);
        // Occlusion of the side the camera sees, whichever way the normal was modelled.
        Frame f = dot(its.shFrame.n, ray.d) > 0 ? Frame(-its.shFrame.n) : its.shFrame;
        Vector3f d = f.toWorld(warp::squareToCosineHemisphere(sampler.next2D()));
        if (dot(d, its.ng) * dot(f.n, its.ng) <= 0) return Color3f(0.0f);
        return scene.rayOccluded(spawnRay(its, d)) ? Color3f(0.0f) : Color3f(1.0f);
    }
    IntegratorNeeds needs() const override { return {.bsdfs = false, .emitters = false}; }
};

TESSERA_REGISTER_CLASS(AOIntegrator, "ao");

}  // namespace tessera
