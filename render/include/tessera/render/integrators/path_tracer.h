// The path tracers and direct-lighting integrators as strategies of one loop.
#pragma once

#include "tessera/render/integrators/montecarlo.h"
#include "tessera/render/integrators/path_vertex.h"

namespace tessera {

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

private:
    PathStrategy s_;
};

}  // namespace tessera
