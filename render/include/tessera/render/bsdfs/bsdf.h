// Bidirectional scattering distribution function, in the local shading frame (+z = normal).
//
// Conventions (Nori's): `wi` points towards where light is *sampled from the integrator's
// point of view*, i.e. `wi` is the direction the integrator arrived from (towards the camera)
// and `wo` is the sampled/queried direction towards the light. eval() returns f(wi, wo)
// without the cosine; sample() returns f * |cos(wo)| / pdf (or the discrete weight).
#pragma once

#include "tessera/render/core/vector.h"
#include "tessera/render/scene/object.h"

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

// Queries of one BSDF for a group of paths (the wavefront renderer groups its paths by BSDF),
// so that a batch costs one virtual call rather than one per path. Arrays are indexed by lane:
// entry lanes[k] for k < n.
struct BSDFBatch {
    const uint32_t* lanes = nullptr;
    uint32_t n = 0;
    BSDFQueryRecord* rec = nullptr;
    const Point2f* u = nullptr;  // sample numbers (sampleBatch only)
    Color3f* value = nullptr;    // evalBatch: f; sampleBatch: the sample weight
    float* pdf = nullptr;        // solid-angle density of rec.wo (0 for discrete samples)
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

    // value = eval(rec), pdf = pdf(rec) for every lane.
    virtual void evalBatch(const BSDFBatch& b) const {
        for (uint32_t k = 0; k < b.n; ++k) {
            uint32_t i = b.lanes[k];
            b.value[i] = eval(b.rec[i]);
            b.pdf[i] = pdf(b.rec[i]);
        }
    }
    // value = sample(rec, u), then pdf = pdf(rec) for smooth samples (else 0), every lane.
    virtual void sampleBatch(const BSDFBatch& b) const {
        for (uint32_t k = 0; k < b.n; ++k) {
            uint32_t i = b.lanes[k];
            b.value[i] = sample(b.rec[i], b.u[i]);
            b.pdf[i] = (b.rec[i].measure == Measure::SolidAngle && !b.value[i].isZero())
                           ? pdf(b.rec[i])
                           : 0.0f;
        }
    }
};

// Base of the BSDFs whose batch calls should run their own eval/sample/pdf without a
// virtual call per lane: `class Foo final : public BatchedBSDF<Foo>`.
template <class Derived>
class BatchedBSDF : public BSDF {
public:
    void evalBatch(const BSDFBatch& b) const override {
        const Derived& d = static_cast<const Derived&>(*this);
        for (uint32_t k = 0; k < b.n; ++k) {
            uint32_t i = b.lanes[k];
            b.value[i] = d.Derived::eval(b.rec[i]);
            b.pdf[i] = d.Derived::pdf(b.rec[i]);
        }
    }
    void sampleBatch(const BSDFBatch& b) const override {
        const Derived& d = static_cast<const Derived&>(*this);
        for (uint32_t k = 0; k < b.n; ++k) {
            uint32_t i = b.lanes[k];
            b.value[i] = d.Derived::sample(b.rec[i], b.u[i]);
            b.pdf[i] = (b.rec[i].measure == Measure::SolidAngle && !b.value[i].isZero())
                           ? d.Derived::pdf(b.rec[i])
                           : 0.0f;
        }
    }
};

}  // namespace tessera
