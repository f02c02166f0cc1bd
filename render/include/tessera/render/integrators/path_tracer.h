// The path tracers and direct-lighting integrators as strategies of one loop.
#pragma once

#include "tessera/render/integrators/montecarlo.h"
#include "tessera/render/integrators/path_vertex.h"

namespace tessera {

class Guide;

// Where paths draw their directions at smooth vertices from a mixture of the BSDF and a
// learnt guide (path_guided, guiding/mixture.h); a null guide: from the BSDF alone.
struct GuideSampling {
    const Guide* guide = nullptr;
    float bsdfFraction = 1;  // the share of BSDF samples where a leaf learnt none of its own
    bool learnFraction = false;
};

class PathTracer : public MonteCarloIntegrator {
public:
    // A path tracer reading maxDepth and rrDepth from the scene.
    PathTracer(const PropertyList& p, PathStrategy s) : MonteCarloIntegrator(p), s_(s) {}
    // A direct-lighting integrator: two segments, no properties, no roulette.
    explicit PathTracer(PathStrategy s) : MonteCarloIntegrator(2, 1 << 30), s_(s) {}

    const PathStrategy& strategy() const { return s_; }

    // The scalar loop: one path at a time, drawing dimension pathdim::bounce(b) + k of
    // the sampler's current sample relative to where the camera left it (the wavefront
    // renderer draws the same ones).
    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const override;
    IntegratorNeeds needs() const override {
        return {.bsdfs = true, .emitters = s_.sampleLights, .shadingNormals = true, .uvs = false};
    }
    const PathTracer* pathTracer() const override { return this; }
    // The guide this thread's paths sample with (none by default).
    virtual GuideSampling guideSampling() const { return {}; }
    // True where only the scalar loop can render this thread's samples (path_guided while it
    // records training statistics, which the wavefront renderer does not).
    virtual bool scalarOnly() const { return false; }

private:
    PathStrategy s_;
};

}  // namespace tessera
