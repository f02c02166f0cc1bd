/* Plugin `direct_ems` (integrator): direct illumination by emitter sampling only: one
 * emitter chosen uniformly, one point sampled on it. No parameters.
 */
#include "integrators/integrator.h"
#include "integrators/lighting.h"

namespace tessera {

class DirectEMS final : public Integrator {
public:
    explicit DirectEMS(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return scene.evalEnvironment(ray);
        Color3f L = emitted(its, ray);
        float u = sampler.next1D();
        Point2f s = sampler.next2D();
        float pSel;
        const Emitter* e = scene.sampleEmitter(u, pSel);
        if (!e) return L;
        EmitterQueryRecord rec(its.p);
        Color3f Le = e->sample(rec, s);
        if (Le.isZero()) return L;
        BSDFQueryRecord b(its.toLocal(-ray.d), its.toLocal(rec.wi), Measure::SolidAngle);
        Color3f f = its.mesh->bsdf()->eval(b);
        if (f.isZero() || scene.rayOccluded(shadowRay(its, rec, e->isDelta()))) return L;
        return L + f * Le * (std::max(0.0f, Frame::cosTheta(b.wo)) / pSel);
    }
};

TESSERA_REGISTER_CLASS(DirectEMS, "direct_ems");

}  // namespace tessera
