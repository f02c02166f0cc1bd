/* Plugin `path_mis` (integrator): path tracer combining next event estimation and BSDF
 * sampling at every vertex with the balance heuristic (both densities in solid angle, the
 * uniform emitter selection included). Discrete BSDF lobes and delta lights have a single
 * strategy and weight 1, so emitters seen through specular chains count exactly once.
 *
 * Parameters:
 *   integer maxDepth  longest path in segments, camera segment included (default -1:
 *                     unlimited; Russian roulette ends paths after 3 bounces)
 */
#include "integrators/integrator.h"
#include "integrators/path_common.h"

namespace tessera {

class PathMIS final : public Integrator {
public:
    explicit PathMIS(const PropertyList& p) : maxDepth_(readMaxDepth(p)) {}

    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const override {
        Color3f L(0.0f), t(1.0f);
        float eta = 1.0f;
        bool discrete = true;   // the previous direction came from the camera or a delta lobe
        float bsdfPdf = 0.0f;   // solid-angle density of the previous BSDF sample
        Point3f prevP;
        Ray3f ray = cameraRay;
        for (int depth = 1;; ++depth) {
            Intersection its;
            if (!scene.rayIntersect(ray, its)) {
                Color3f Le = scene.evalEnvironment(ray);
                if (!Le.isZero()) {
                    float w = discrete ? 1.0f
                                       : balanceHeuristic(bsdfPdf,
                                                          environmentPdf(scene, prevP, ray.d));
                    L += t * Le * w;
                }
                break;
            }
            Color3f Le = emitted(its, ray);
            if (!Le.isZero()) {
                float w = discrete ? 1.0f
                                   : balanceHeuristic(bsdfPdf, emitterPdf(scene, prevP, its, ray.d));
                L += t * Le * w;
            }
            if (maxDepth_ > 0 && depth >= maxDepth_) break;
            const BSDF& bsdf = *its.mesh->bsdf();
            Vector3f wi = its.toLocal(-ray.d);
            if (bsdf.hasSmoothComponent()) L += t * sampleDirect(scene, sampler, its, bsdf, wi, true);
            if (!russianRoulette(sampler, depth - 1, t, eta)) break;
            BSDFQueryRecord b(wi);
            b.uv = its.uv;
            Color3f w = bsdf.sample(b, sampler.next2D());
            if (w.isZero()) break;
            t *= w;
            eta *= b.eta;
            discrete = b.measure == Measure::Discrete;
            bsdfPdf = discrete ? 0.0f : bsdf.pdf(b);
            prevP = its.p;
            ray = spawnRay(its, its.toWorld(b.wo));
        }
        return L;
    }

private:
    int maxDepth_;
};

TESSERA_REGISTER_CLASS(PathMIS, "path_mis");

}  // namespace tessera
