#pragma once

#include <cstdint>
#include <vector>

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

// An integrator that learns from samples of its own before the image's (path_guided). The
// renderers run its training iterations first (render/training.h), each over the whole image
// with samples the image does not reuse; the image is then rendered by what was learnt.
class Trainable {
public:
    virtual ~Trainable() = default;
    // Forgets what an earlier render taught it: every render trains from the start, so that
    // its image does not depend on what the same scene rendered before.
    virtual void startTraining() = 0;
    // Samples per pixel of each training iteration, for an image of `imageSpp`.
    virtual std::vector<uint64_t> trainingSchedule(uint64_t imageSpp) const = 0;
    // Before iteration `k` of the schedule renders: record what its paths find.
    virtual void beginIteration(size_t k) = 0;
    // After it: learn from the records (no render runs meanwhile). spp 0: the iteration was
    // cut short; forget its records and keep what was learnt before it.
    virtual void endIteration(size_t k, uint64_t spp) = 0;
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
    // Non-null for integrators with training iterations. Their state lives outside the
    // integrator object, which renders see as const.
    virtual Trainable* trainable() const { return nullptr; }
};

}  // namespace tessera
