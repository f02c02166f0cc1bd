/* Plugin `path_mats` (integrator): unidirectional path tracer with BSDF sampling only.
 * Emission is collected wherever a sampled path happens to hit an emitter (or escapes to a
 * light at infinity); point lights are never reached.
 *
 * Parameters:
 *   integer maxDepth  longest path in segments, camera segment included (default -1:
 *                     unlimited; Russian roulette ends paths after 3 bounces)
 */
#include "integrators/integrator.h"
#include "integrators/path_common.h"

namespace tessera {

class PathMATS final : public Integrator {
public:
    explicit PathMATS(const PropertyList& p) : maxDepth_(readMaxDepth(p)) {}

    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const override {
        Color3f L(0.0f), t(1.0f);
        float eta = 1.0f;
        Ray3f ray = cameraRay;
        for (int depth = 1;; ++depth) {
            Intersection its;
            if (!scene.rayIntersect(ray, its)) {
                L += t * scene.evalEnvironment(ray);
                break;
            }
            L += t * emitted(its, ray);
            if (maxDepth_ > 0 && depth >= maxDepth_) break;
            if (!russianRoulette(sampler, depth - 1, t, eta)) break;
            BSDFQueryRecord b(its.toLocal(-ray.d));
            b.uv = its.uv;
            Color3f w = its.mesh->bsdf()->sample(b, sampler.next2D());
            if (w.isZero()) break;
            t *= w;
            eta *= b.eta;
            ray = spawnRay(its, its.toWorld(b.wo));
        }
        return L;
    }
    IntegratorNeeds needs() const override { return {.emitters = false}; }

private:
    int maxDepth_;
};

TESSERA_REGISTER_CLASS(PathMATS, "path_mats");

}  // namespace tessera
