/* Plugin `direct_mis` (integrator): direct illumination combining one emitter sample and one
 * BSDF sample with the balance heuristic (both densities in solid angle, emitter selection
 * included). Delta lights and discrete BSDF lobes get weight 1 on their only strategy.
 * No parameters.
 */
#include "integrators/integrator.h"
#include "integrators/lighting.h"

namespace tessera {

class DirectMIS final : public Integrator {
public:
    explicit DirectMIS(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return scene.evalEnvironment(ray);
        Color3f L = emitted(its, ray);
        const BSDF* bsdf = its.mesh->bsdf();
        Vector3f wiLocal = its.toLocal(-ray.d);

        // Emitter sampling.
        float u = sampler.next1D();
        Point2f s = sampler.next2D();
        float pSel;
        const Emitter* e = scene.sampleEmitter(u, pSel);
        if (e) {
            EmitterQueryRecord rec(its.p);
            Color3f Le = e->sample(rec, s);
            if (!Le.isZero()) {
                BSDFQueryRecord b(wiLocal, its.toLocal(rec.wi), Measure::SolidAngle);
                Color3f f = bsdf->eval(b);
                if (!f.isZero() && !scene.rayOccluded(shadowRay(its, rec, e->isDelta()))) {
                    float w = e->isDelta() ? 1.0f
                                           : balanceHeuristic(rec.pdf * pSel, bsdf->pdf(b));
                    L += f * Le * (w * std::max(0.0f, Frame::cosTheta(b.wo)) / pSel);
                }
            }
        }

        // BSDF sampling.
        BSDFQueryRecord b(wiLocal);
        b.uv = its.uv;
        Color3f wgt = bsdf->sample(b, sampler.next2D());
        if (wgt.isZero()) return L;
        Vector3f d = its.toWorld(b.wo);
        Ray3f next = spawnRay(its, d);
        Intersection hit;
        if (!scene.rayIntersect(next, hit)) {
            Color3f Lenv = scene.evalEnvironment(next);
            if (Lenv.isZero()) return L;
            float w = 1.0f;
            if (b.measure != Measure::Discrete) {
                float pe = 0;
                for (const Emitter* env : scene.infiniteEmitters()) {
                    EmitterQueryRecord rec(its.p);
                    rec.wi = d;
                    rec.dist = kInfinity;
                    pe += env->pdf(rec);
                }
                w = balanceHeuristic(bsdf->pdf(b), pe * scene.emitterSelectionPdf());
            }
            return L + wgt * Lenv * w;
        }
        Color3f Le = emitted(hit, next);
        if (Le.isZero()) return L;
        float w = b.measure == Measure::Discrete
                      ? 1.0f
                      : balanceHeuristic(bsdf->pdf(b), emitterPdf(scene, its.p, hit, d));
        return L + wgt * Le * w;
    }
};

TESSERA_REGISTER_CLASS(DirectMIS, "direct_mis");

}  // namespace tessera
