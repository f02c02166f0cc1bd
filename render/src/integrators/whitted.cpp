/* Plugin `whitted` (integrator): Nori's Whitted-style ray tracer. At a surface with a smooth
 * BSDF: emitted radiance plus one emitter sample (direct light only). At a specular surface
 * (mirror, glass): emitted radiance plus the BSDF-sampled continuation, followed with
 * probability 0.95 and weighted by 1/0.95, so specular chains end without bias.
 * No parameters.
 */
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/integrators/lighting.h"

namespace tessera {

class Whitted final : public Integrator {
public:
    explicit Whitted(const PropertyList&) {}

    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const override {
        Color3f L(0.0f), t(1.0f);
        Ray3f ray = cameraRay;
        while (true) {
            Intersection its;
            if (!scene.rayIntersect(ray, its)) {
                L += t * scene.evalEnvironment(ray);
                break;
            }
            L += t * emitted(its, ray);
            const BSDF& bsdf = *its.mesh->bsdf();
            Vector3f wi = its.toLocal(-ray.d);
            if (bsdf.hasSmoothComponent()) {
                L += t * sampleDirect(scene, sampler, its, bsdf, wi, false);
                break;
            }
            // The BSDF's pair first and roulette from a pair of its own: every vertex then
            // starts on an even dimension, where a low-discrepancy sampler's 2-D points are.
            Point2f uBsdf = sampler.next2D();
            if (sampler.next2D().x >= 0.95f) break;
            BSDFQueryRecord b(wi);
            b.uv = its.uv;
            Color3f w = bsdf.sample(b, uBsdf);
            if (w.isZero()) break;
            t *= w / 0.95f;
            ray = spawnRay(its, its.toWorld(b.wo));
        }
        return L;
    }
};

TESSERA_REGISTER_CLASS(Whitted, "whitted");

}  // namespace tessera
