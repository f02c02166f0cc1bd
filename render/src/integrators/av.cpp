/* Plugin `av` (integrator): average visibility within a distance, with uniformly sampled
 * hemisphere directions: 1 when nothing is hit within `length`, else 0.
 *
 * Parameters:
 *   float length  visibility ray length (default 1)
 */
#include "tessera/render/core/warp.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

class AverageVisibility final : public Integrator {
public:
    explicit AverageVisibility(const PropertyList& p) {
        length_ = p.getFloat("length", 1.0f);
        if (!(length_ > 0)) p.fail("length", "must be positive");
    }
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override {
        Intersection its;
        if (!scene.rayIntersect(ray, its)) return Color3f(1.0f);
        Frame f = dot(its.shFrame.n, ray.d) > 0 ? Frame(-its.shFrame.n) : its.shFrame;
        Vector3f d = f.toWorld(warp::squareToUniformHemisphere(sampler.next2D()));
        Ray3f r = spawnRay(its, d);
        r.maxt = length_;
        return scene.rayOccluded(r) ? Color3f(0.0f) : Color3f(1.0f);
    }
    IntegratorNeeds needs() const override { return {.bsdfs = false, .emitters = false}; }

private:
    float length_;
};

TESSERA_REGISTER_CLASS(AverageVisibility, "av");

}  // namespace tessera
