// The steps of one path vertex, shared by the scalar path loop (PathTracer::Li) and the
// wavefront renderer (render/wavefront.cpp), which runs each step over a batch of paths. Light
// sampling is split around the BSDF evaluation, and BSDF sampling is left to the caller, so
// that the wavefront renderer can make those calls once per group of paths with one BSDF.
#pragma once

#include <utility>

#include "tessera/render/integrators/lighting.h"
#include "tessera/render/integrators/path_dimensions.h"

namespace tessera {

// Which estimators a path tracer combines (pbrt-v4's SimplePathIntegrator flags).
struct PathStrategy {
    bool sampleLights = true;  // next event estimation at every vertex with a smooth BSDF
    bool sampleBSDF = true;    // continue the path by BSDF sampling (else end after the vertex)
    bool mis = true;           // weight light and BSDF sampling with the power heuristic;
                               // without it, emission found by BSDF sampling counts only where
                               // light sampling could not have found it (after delta lobes)
};

struct PathState {
    Color3f beta{1.0f};    // throughput
    Color3f L{0.0f};       // radiance gathered so far
    float eta = 1.0f;      // product of the relative IORs crossed (for Russian roulette)
    float bsdfPdf = 0;     // solid-angle density of the BSDF sample that made the current ray
    Point3f prevP;         // the vertex the current ray left
    int depth = 1;         // segment the current ray traces (1 = from the camera)
    bool discrete = true;  // the current ray came from the camera or a delta lobe
};

// Weight of radiance that the current ray finds (an emitter it hits or a light at infinity
// it escapes to). `lightPdf()` is the density with which light sampling from prevP would have
// picked that direction; it is evaluated only when the weight needs it.
template <class LightPdf>
float emissionWeight(const PathStrategy& s, const PathState& st, LightPdf&& lightPdf) {
    if (st.discrete || !s.sampleLights) return 1.0f;
    if (!s.mis) return 0.0f;
    return misWeight(st.bsdfPdf, lightPdf());
}

// Radiance reaching the current ray that leaves the scene, weighted.
inline Color3f escapedRadiance(const Scene& scene, const PathStrategy& s, const PathState& st,
                               const Ray3f& ray) {
    Color3f Le = scene.evalEnvironment(ray);
    if (Le.isZero()) return Le;
    return Le * emissionWeight(s, st, [&] { return environmentPdf(scene, st.prevP, ray.d); });
}

// Radiance emitted towards the current ray by the surface it hit, weighted.
inline Color3f hitRadiance(const Scene& scene, const PathStrategy& s, const PathState& st,
                           const Intersection& its, const Ray3f& ray) {
    Color3f Le = emitted(its, ray);
    if (Le.isZero()) return Le;
    return Le * emissionWeight(s, st, [&] { return emitterPdf(scene, st.prevP, its, ray.d); });
}

// Applies a BSDF sample (weight `w`, density `pdf` for smooth lobes) to the path's state,
// without spawning its next ray. False when the path ends.
inline bool advancePath(PathState& st, const Point3f& p, const BSDFQueryRecord& b, const Color3f& w,
                        float pdf) {
    if (w.isZero()) return false;
    st.beta *= w;
    st.eta *= b.eta;
    st.discrete = b.measure == Measure::Discrete;
    st.bsdfPdf = st.discrete ? 0.0f : pdf;
    st.prevP = p;
    ++st.depth;
    return true;
}
inline bool advancePath(PathState& st, const Intersection& its, const BSDFQueryRecord& b,
                        const Color3f& w, float pdf) {
    return advancePath(st, its.p, b, w, pdf);
}

// advancePath, and the path's next ray. False when the path ends.
inline bool continuePath(PathState& st, const Intersection& its, const BSDFQueryRecord& b,
                         const Color3f& w, float pdf, Ray3f& ray) {
    if (!advancePath(st, its, b, w, pdf)) return false;
    ray = spawnRay(its, its.toWorld(b.wo));
    return true;
}

// Next event estimation at a vertex of the scalar loop, with the numbers of bounce dimension
// `dim` (path_dimensions.h): lightContribution (lighting.h).
template <class BsdfPdf>
Color3f sampleLightAt(const Scene& scene, Sampler& sampler, uint32_t dim, const Intersection& its,
                      const BSDF& bsdf, const Vector3f& wi, bool mis, const Color3f& beta,
                      BsdfPdf&& bsdfPdf) {
    sampler.setDimension(dim + pathdim::kLightSelect);
    float uSelect = sampler.next1D();
    sampler.setDimension(dim + pathdim::kLightPoint);
    Point2f uPoint = sampler.next2D();
    return lightContribution(scene, its, bsdf, wi, uSelect, uPoint, mis, beta,
                             std::forward<BsdfPdf>(bsdfPdf));
}

}  // namespace tessera
