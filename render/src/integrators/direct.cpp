/* Plugin `direct` (integrator): direct illumination from every emitter, one sample each.
 * Exact for point lights (its purpose in Nori's course); unbiased for other emitters.
 * Emission of directly visible surfaces is included. No parameters.
 */
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/integrators/lighting.h"

namespace tessera {

class DirectIntegrator final : public Integrator {
public:
    explicit DirectIntegrator(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return scene.evalEnvironment(ray);
        Color3f L = emitted(its, ray);
        const BSDF* bsdf = its.mesh->bsdf();
        Vector3f wiLocal = its.toLocal(-ray.d);
        for (auto& e : scene.emitters()) {
            EmitterQueryRecord rec(its.p);
            Color3f Le = e->sample(rec, sampler.next2D());
            if (Le.isZero()) continue;
            BSDFQueryRecord b(wiLocal, its.toLocal(rec.wi), Measure::SolidAngle);
            Color3f f = bsdf->eval(b);
            if (f.isZero()) continue;
            if (scene.rayOccluded(shadowRay(its, rec, e->isDelta()))) continue;
            L += f * Le * std::max(0.0f, Frame::cosTheta(b.wo));
        }
        return L;
    }
};

TESSERA_REGISTER_CLASS(DirectIntegrator, "direct");

}  // namespace tessera
