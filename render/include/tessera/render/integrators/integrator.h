#pragma once

#include "tessera/render/core/ray.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class Scene;
class PathTracer;

// What an integrator reads from the scene, so the scene builds nothing else.
struct IntegratorNeeds {
    bool bsdfs = true;           // BSDF evaluation/sampling
    bool emitters = true;        // emitter sampling (area distributions over light meshes)
    bool shadingNormals = true;  // interpolated vertex normals (else face normals suffice)
    bool uvs = false;            // texture coordinates (nothing in Tessera uses them yet)
};

class Integrator : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Integrator;
    ObjectType objectType() const override { return kObjectType; }

    virtual void preprocess(const Scene&) {}
    // Radiance arriving along `ray`.
    virtual Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const = 0;
    virtual IntegratorNeeds needs() const { return {}; }
    // Non-null for the integrators the wavefront renderer runs (render/wavefront.h).
    virtual const PathTracer* pathTracer() const { return nullptr; }
};

}  // namespace tessera
