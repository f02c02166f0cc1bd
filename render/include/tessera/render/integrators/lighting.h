// Small pieces every lighting integrator shares: emission, light sampling, MIS weights.
#pragma once

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/emitters/emitter.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

// Shadow ray from a hit point to an emitter sample (towards infinity for distant lights).
inline Ray3f shadowRay(const Intersection& its, const EmitterQueryRecord& rec, bool delta) {
    if (!std::isfinite(rec.dist)) return spawnRay(its, rec.wi);
    return spawnRayTo(its, rec.p, delta ? nullptr : &rec.n);
}

// Radiance emitted by the surface at `its` towards the ray's origin.
inline Color3f emitted(const Intersection& its, const Ray3f& ray) {
    const Emitter* e = its.mesh->emitter();
    if (!e) return Color3f(0.0f);
    EmitterQueryRecord rec(ray.o, its.p, its.emitterNormal());
    rec.wi = ray.d;
    return e->eval(rec);
}

// Solid-angle density with which emitter sampling (selection included) would have chosen
// the emitter point at `its`, seen from `ref`.
inline float emitterPdf(const Scene& scene, const Point3f& ref, const Intersection& its,
                        const Vector3f& wi) {
    const Emitter* e = its.mesh->emitter();
    if (!e) return 0.0f;
    EmitterQueryRecord rec(ref, its.p, its.emitterNormal());
    rec.wi = wi;
    return e->pdf(rec) * scene.emitterSelectionPdf();
}

// The MIS weight of a strategy of density a against one of density b: the power heuristic
// (exponent 2), as Mitsuba's direct and path integrators use. Where one strategy is clearly
// the better one it gives it more of the weight than the balance heuristic does, which
// lowers the variance (docs/convergence.md); the two strategies' weights still sum to 1.
inline float misWeight(float a, float b) {
    a *= a;
    b *= b;
    float s = a + b;
    return s > 0 ? a / s : 0.0f;
}

// Solid-angle density with which emitter sampling from `ref` would pick direction `d`
// escaping the scene (lights at infinity; selection probability included).
inline float environmentPdf(const Scene& scene, const Point3f& ref, const Vector3f& d) {
    float pe = 0;
    for (const Emitter* env : scene.infiniteEmitters()) {
        EmitterQueryRecord rec(ref);
        rec.wi = d;
        rec.dist = kInfinity;
        pe += env->pdf(rec);
    }
    return pe * scene.emitterSelectionPdf();
}

// A light sample taken at a vertex, before its BSDF is evaluated.
struct LightQuery {
    EmitterQueryRecord rec;
    Color3f Le;      // radiance / solid-angle density (selection not included)
    float pSel = 0;  // selection probability of the emitter
    bool delta = false;
};

// Picks an emitter and a point on it as seen from `its`; fills `b` (local wi, wo) for the
// BSDF evaluation. False when nothing can arrive.
inline bool sampleLight(const Scene& scene, const Intersection& its, const Vector3f& wiLocal,
                        float uSelect, Point2f uPoint, LightQuery& q, BSDFQueryRecord& b) {
    const Emitter* e = scene.sampleEmitter(uSelect, q.pSel);
    if (!e || !(q.pSel > 0)) return false;
    q.rec = EmitterQueryRecord(its.p);
    q.Le = e->sample(q.rec, uPoint);
    if (q.Le.isZero()) return false;
    q.delta = e->isDelta();
    b = BSDFQueryRecord(wiLocal, its.toLocal(q.rec.wi), Measure::SolidAngle);
    b.uv = its.uv;
    return true;
}

// The unoccluded contribution of a light sample given the BSDF's value `f` and density
// `bsdfPdf` for it; false when it carries nothing.
inline bool lightWeight(const LightQuery& q, const BSDFQueryRecord& b, const Color3f& f,
                        float bsdfPdf, bool mis, const Color3f& beta, Color3f& contribution) {
    if (f.isZero()) return false;
    float cosO = std::max(0.0f, Frame::cosTheta(b.wo));
    if (cosO == 0) return false;
    float w = (mis && !q.delta) ? misWeight(q.rec.pdf * q.pSel, bsdfPdf) : 1.0f;
    contribution = beta * f * q.Le * (w * cosO / q.pSel);
    return true;
}

// lightWeight, and the shadow ray that decides whether the contribution counts.
inline bool finishLight(const LightQuery& q, const Intersection& its, const BSDFQueryRecord& b,
                        const Color3f& f, float bsdfPdf, bool mis, const Color3f& beta,
                        Color3f& contribution, Ray3f& shadow) {
    if (!lightWeight(q, b, f, bsdfPdf, mis, beta, contribution)) return false;
    shadow = shadowRay(its, q.rec, q.delta);
    return true;
}

// The unoccluded contribution of one emitter sample drawn with numbers (uSelect, uPoint) for
// the smooth part of the BSDF at `its`, or zero: beta * f * Le * cos / (pdf * selection pdf),
// with mis times the MIS weight against the density bsdfPdf(b) with which the vertex's own
// direction sampling picks b.wo. Delta lights get weight 1 (BSDF sampling cannot hit them).
template <class BsdfPdf>
Color3f lightContribution(const Scene& scene, const Intersection& its, const BSDF& bsdf,
                          const Vector3f& wiLocal, float uSelect, Point2f uPoint, bool mis,
                          const Color3f& beta, BsdfPdf&& bsdfPdf) {
    LightQuery q;
    BSDFQueryRecord b;
    if (!sampleLight(scene, its, wiLocal, uSelect, uPoint, q, b)) return Color3f(0.0f);
    Color3f f = bsdf.eval(b), c;
    Ray3f shadow;
    if (!finishLight(q, its, b, f, mis && !f.isZero() ? bsdfPdf(b) : 0.0f, mis, beta, c, shadow))
        return Color3f(0.0f);
    return scene.rayOccluded(shadow) ? Color3f(0.0f) : c;
}

// One emitter sample (uniform selection, as Nori) drawing its numbers from the sampler in
// order (lightContribution, with the BSDF's own density). The point comes first, as in the
// path loop (path_dimensions.h): from an even dimension it is one 2-D point of a
// low-discrepancy sampler's pairs instead of halves of two.
inline Color3f sampleDirect(const Scene& scene, Sampler& sampler, const Intersection& its,
                            const BSDF& bsdf, const Vector3f& wiLocal, bool mis) {
    Point2f uPoint = sampler.next2D();
    float uSelect = sampler.next1D();
    return lightContribution(scene, its, bsdf, wiLocal, uSelect, uPoint, mis, Color3f(1.0f),
                             [&](const BSDFQueryRecord& b) { return bsdf.pdf(b); });
}

}  // namespace tessera
