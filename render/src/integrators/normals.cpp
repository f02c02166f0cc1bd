/* Plugin `normals` (integrator): the absolute shading normal at the first hit, as a colour.
 * No parameters. Reads no BSDF and no emitter.
 */
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

class NormalIntegrator final : public Integrator {
public:
    explicit NormalIntegrator(const PropertyList&) {}
    Color3f Li(const Scene& scene, Sampler&, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return Color3f(0.0f);
        Normal3f n = its.shFrame.n;
        return Color3f(std::abs(n.x), std::abs(n.y), std::abs(n.z));
    }
    IntegratorNeeds needs() const override { return {.bsdfs = false, .emitters = false}; }
};

TESSERA_REGISTER_CLASS(NormalIntegrator, "normals");

}  // namespace tessera
