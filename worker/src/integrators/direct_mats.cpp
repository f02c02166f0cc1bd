/* Plugin `direct_mats` (integrator): direct illumination by BSDF sampling only: one BSDF
 * sample, counted if it reaches an emitter. Point lights cannot be reached this way.
 * No parameters.
 */
#include "integrators/integrator.h"
#include "integrators/lighting.h"

namespace tessera {

class DirectMATS final : public Integrator {
public:
    explicit DirectMATS(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return scene.evalEnvironment(ray);
        Color3f L = emitted(its, ray);
        BSDFQueryRecord b(its.toLocal(-ray.d));
        b.uv = its.uv;
        Color3f w = its.mesh->bsdf()->sample(b, sampler.next2D());
        if (w.isZero()) return L;
        Ray3f next = spawnRay(its, its.toWorld(b.wo));
        Intersection hit;
        if (!scene.rayIntersect(next, hit)) return L + w * scene.evalEnvironment(next);
        return L + w * emitted(hit, next);
    }
    IntegratorNeeds needs() const override { return {.emitters = false}; }
};

TESSERA_REGISTER_CLASS(DirectMATS, "direct_mats");

}  // namespace tessera
