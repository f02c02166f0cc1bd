// Bidirectional scattering distribution function, in the local shading frame (+z = normal).
//
// Conventions (Nori's): `wi` points towards where light is *sampled from the integrator's
// point of view*, i.e. `wi` is the direction the integrator arrived from (towards the camera)
// and `wo` is the sampled/queried direction towards the light. eval() returns f(wi, wo)
// without the cosine; sample() returns f * |cos(wo)| / pdf (or the discrete weight).
#pragma once

#include "core/vector.h"
#include "scene/object.h"

namespace tessera {

enum class Measure { Unknown, SolidAngle, Discrete };

struct BSDFQueryRecord {
    Vector3f wi;
    Vector3f wo;
    // Relative IOR of the scattering event (1 unless refracted); the path tracers use
    // the product along the path for Russian roulette.
    float eta = 1.0f;
    Measure measure = Measure::Unknown;
    Point2f uv;

    BSDFQueryRecord() = default;
    explicit BSDFQueryRecord(const Vector3f& wi_) : wi(wi_) {}
    BSDFQueryRecord(const Vector3f& wi_, const Vector3f& wo_, Measure m)
        : wi(wi_), wo(wo_), measure(m) {}
};

class BSDF : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::BSDF;
    ObjectType objectType() const override { return kObjectType; }

    // Samples wo; fills measure and eta; returns the sample weight (zero on failure).
    virtual Color3f sample(BSDFQueryRecord& rec, const Point2f& sample) const = 0;
    // f(wi, wo) for rec.measure == SolidAngle; zero otherwise.
    virtual Color3f eval(const BSDFQueryRecord& rec) const = 0;
    // Solid-angle density of sample() producing rec.wo; zero for discrete lobes.
    virtual float pdf(const BSDFQueryRecord& rec) const = 0;
    // True when the BSDF has a smooth (non-delta) lobe, so that emitter sampling can reach
    // it; false for purely specular BSDFs (mirror, dielectric).
    virtual bool hasSmoothComponent() const { return false; }
};

}  // namespace tessera
