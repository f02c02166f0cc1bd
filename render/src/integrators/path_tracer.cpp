/* Plugins `path_mats`, `path_ems`, `path_mis`, `direct_mats`, `direct_ems`, `direct_mis`
 * (integrators): one path loop with three strategies (PathStrategy).
 *
 *   path_mats    BSDF sampling only; emission counts wherever a path hits it (point lights
 *                are never reached)
 *   path_ems     next event estimation at every vertex with a smooth BSDF, continued by BSDF
 *                sampling; emission found by BSDF sampling counts only after a delta lobe or
 *                from the camera, so every emitter contributes exactly once
 *   path_mis     both at every vertex, weighted by the power heuristic (solid-angle
 *                densities, the uniform emitter selection included); delta lobes and delta
 *                lights have a single strategy and weight 1
 *   direct_*     the same with two segments (camera, one bounce) and no roulette; direct_ems
 *                takes no BSDF sample at all
 *
 * Parameters (path_* only):
 *   integer maxDepth  longest path in segments, camera segment included (default -1:
 *                     unlimited)
 *   integer rrDepth   bounces before Russian roulette may end a path (default 4)
 * The direct_* integrators take no parameters.
 */
#include "tessera/render/integrators/path_tracer.h"

#include "tessera/render/integrators/path_dimensions.h"

namespace tessera {

Color3f PathTracer::Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const {
    // Relative to the camera's dimensions, so that a caller which drew none still gets
    // distinct numbers per decision.
    const uint32_t base = sampler.dimension() - pathdim::kFirstBounce;
    const bool lights = s_.sampleLights && !scene.emitters().empty();
    PathState st;
    Ray3f ray = cameraRay;
    for (;;) {
        const uint32_t d = base + pathdim::bounce(uint32_t(st.depth - 1));
        Intersection its;
        if (!scene.rayIntersect(ray, its)) {
            if (!scene.infiniteEmitters().empty())
                st.L += st.beta * escapedRadiance(scene, s_, st, ray);
            break;
        }
        st.L += st.beta * hitRadiance(scene, s_, st, its, ray);
        if (maxDepth_ > 0 && st.depth >= maxDepth_) break;
        const BSDF& bsdf = *its.mesh->bsdf();
        Vector3f wi = its.toLocal(-ray.d);
        if (lights && bsdf.hasSmoothComponent())
            st.L += sampleLightAt(scene, sampler, d, its, bsdf, wi, s_.mis, st.beta,
                                  [&](const BSDFQueryRecord& b) { return bsdf.pdf(b); });
        if (!s_.sampleBSDF) break;
        sampler.setDimension(d + pathdim::kRoulette);
        if (!russianRoulette(sampler.next1D(), st.depth - 1, rrDepth_, st.beta, st.eta)) break;
        sampler.setDimension(d + pathdim::kBsdf);
        BSDFQueryRecord b(wi);
        b.uv = its.uv;
        Color3f w = bsdf.sample(b, sampler.next2D());
        float pdf = (s_.mis && !w.isZero() && b.measure != Measure::Discrete) ? bsdf.pdf(b) : 0.0f;
        if (!continuePath(st, its, b, w, pdf, ray)) break;
    }
    return st.L;
}

namespace {

class PathMATS final : public PathTracer {
public:
    explicit PathMATS(const PropertyList& p) : PathTracer(p, {false, true, false}) {}
};
class PathEMS final : public PathTracer {
public:
    explicit PathEMS(const PropertyList& p) : PathTracer(p, {true, true, false}) {}
};
class PathMIS final : public PathTracer {
public:
    explicit PathMIS(const PropertyList& p) : PathTracer(p, {true, true, true}) {}
};
class DirectMATS final : public PathTracer {
public:
    explicit DirectMATS(const PropertyList&) : PathTracer(PathStrategy{false, true, false}) {}
};
class DirectEMS final : public PathTracer {
public:
    explicit DirectEMS(const PropertyList&) : PathTracer(PathStrategy{true, false, false}) {}
};
class DirectMIS final : public PathTracer {
public:
    explicit DirectMIS(const PropertyList&) : PathTracer(PathStrategy{true, true, true}) {}
};

}  // namespace

TESSERA_REGISTER_CLASS(PathMATS, "path_mats");
TESSERA_REGISTER_CLASS(PathEMS, "path_ems");
TESSERA_REGISTER_CLASS(PathMIS, "path_mis");
TESSERA_REGISTER_CLASS(DirectMATS, "direct_mats");
TESSERA_REGISTER_CLASS(DirectEMS, "direct_ems");
TESSERA_REGISTER_CLASS(DirectMIS, "direct_mis");

}  // namespace tessera
