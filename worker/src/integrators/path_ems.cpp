/* Plugin `path_ems` (integrator): path tracer with next event estimation. At every vertex
 * whose BSDF has a smooth component one emitter sample is taken; the BSDF is then sampled
 * for the next direction. Emission found by that BSDF sample counts only after a discrete
 * (specular) bounce or from the camera, because emitter sampling already accounted for it
 * otherwise: every emitter contributes exactly once, also through mirror and glass chains.
 *
 * Parameters:
 *   integer maxDepth  longest path in segments, camera segment included (default -1:
 *                     unlimited; Russian roulette ends paths after 3 bounces)
 */
#include "integrators/integrator.h"
#include "integrators/path_common.h"

namespace tessera {

class PathEMS final : public Integrator {
public:
    explicit PathEMS(const PropertyList& p) : maxDepth_(readMaxDepth(p)) {}

    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const override {
        Color3f L(0.0f), t(1.0f);
        float eta = 1.0f;
        bool countEmission = true;  // the camera ray, or a discrete bounce before this hit
        Ray3f ray = cameraRay;
        for (int depth = 1;; ++depth) {
            Intersection its;
            if (!scene.rayIntersect(ray, its)) {
                if (countEmission) L += t * scene.evalEnvironment(ray);
                break;
            }
            if (countEmission) L += t * emitted(its, ray);
            if (maxDepth_ > 0 && depth >= maxDepth_) break;
            const BSDF& bsdf = *its.mesh->bsdf();
            Vector3f wi = its.toLocal(-ray.d);
            if (bsdf.hasSmoothComponent()) L += t * sampleDirect(scene, sampler, its, bsdf, wi, false);
            if (!russianRoulette(sampler, depth - 1, t, eta)) break;
            BSDFQueryRecord b(wi);
            b.uv = its.uv;
            Color3f w = bsdf.sample(b, sampler.next2D());
            if (w.isZero()) break;
            t *= w;
            eta *= b.eta;
            countEmission = b.measure == Measure::Discrete;
            ray = spawnRay(its, its.toWorld(b.wo));
        }
        return L;
    }

private:
    int maxDepth_;
};

TESSERA_REGISTER_CLASS(PathEMS, "path_ems");

}  // namespace tessera
