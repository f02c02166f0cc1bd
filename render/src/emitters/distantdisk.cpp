/* Plugin `distantdisk` (emitter): light at infinity with constant radiance inside a cone.
 * From the ETH Nori course.
 *
 * Parameters:
 *   color     radiance  radiance inside the cone (default 1)
 *   float     thetaA    half-angle of the cone in degrees (default 5)
 *   transform toWorld   orientation: the cone is around local +z (translation is ignored)
 */
#include "tessera/render/core/frame.h"
#include "tessera/render/core/transform.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/emitters/emitter.h"

namespace tessera {

class DistantDisk final : public Emitter {
public:
    explicit DistantDisk(const PropertyList& p) {
        radiance_ = p.getColor("radiance", Color3f(1.0f));
        float theta = p.getFloat("thetaA", 5.0f);
        if (!(theta > 0 && theta <= 180)) p.fail("thetaA", "must lie in (0, 180] degrees");
        cosThetaMax_ = std::cos(degToRad(theta));
        Transform t = p.getTransform("toWorld", Transform());
        Vector3f z = normalize(t.vector(Vector3f(0, 0, 1)));
        Vector3f x = t.vector(Vector3f(1, 0, 0));
        // Re-orthonormalise: only the rotation of toWorld matters.
        x = normalize(x - z * dot(x, z));
        frame_.n = z;
        frame_.s = x;
        frame_.t = cross(z, x);
    }
    Color3f sample(EmitterQueryRecord& rec, const Point2f& s) const override {
        Vector3f local = warp::squareToUniformCone(s, cosThetaMax_);
        rec.wi = normalize(frame_.toWorld(local));
        rec.dist = kInfinity;
        rec.n = -rec.wi;
        rec.p = rec.ref + rec.wi;
        rec.pdf = warp::squareToUniformConePdf(local, cosThetaMax_);
        if (!(rec.pdf > 0)) return Color3f(0.0f);
        return radiance_ / rec.pdf;
    }
    Color3f eval(const EmitterQueryRecord& rec) const override {
        return dot(frame_.n, rec.wi) >= cosThetaMax_ ? radiance_ : Color3f(0.0f);
    }
    float pdf(const EmitterQueryRecord& rec) const override {
        Vector3f local = frame_.toLocal(rec.wi);
        return warp::squareToUniformConePdf(local, cosThetaMax_);
    }
    bool isInfinite() const override { return true; }

private:
    Color3f radiance_;
    float cosThetaMax_;
    Frame frame_;
};

TESSERA_REGISTER_CLASS(DistantDisk, "distantdisk");

}  // namespace tessera
