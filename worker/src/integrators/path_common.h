// Pieces shared by the path tracers (whitted, path_mats, path_ems, path_mis).
#pragma once

#include <algorithm>

#include "integrators/lighting.h"

namespace tessera {

// One emitter sample (uniform selection, as Nori) for the smooth part of the BSDF at `its`:
// unoccluded f * Le * cos / (pdf * selection pdf), optionally times the balance-heuristic
// weight against BSDF sampling. Delta lights get weight 1 (BSDF sampling cannot hit them).
inline Color3f sampleDirect(const Scene& scene, Sampler& sampler, const Intersection& its,
                            const BSDF& bsdf, const Vector3f& wiLocal, bool mis) {
    float u = sampler.next1D();
    Point2f s = sampler.next2D();
    float pSel;
    const Emitter* e = scene.sampleEmitter(u, pSel);
    if (!e || !(pSel > 0)) return Color3f(0.0f);
    EmitterQueryRecord rec(its.p);
    Color3f Le = e->sample(rec, s);
    if (Le.isZero()) return Color3f(0.0f);
    BSDFQueryRecord b(wiLocal, its.toLocal(rec.wi), Measure::SolidAngle);
    b.uv = its.uv;
    Color3f f = bsdf.eval(b);
    if (f.isZero()) return Color3f(0.0f);
    float cosO = std::max(0.0f, Frame::cosTheta(b.wo));
    if (cosO == 0) return Color3f(0.0f);
    if (scene.rayOccluded(shadowRay(its, rec, e->isDelta()))) return Color3f(0.0f);
    float w = (mis && !e->isDelta()) ? balanceHeuristic(rec.pdf * pSel, bsdf.pdf(b)) : 1.0f;
    return f * Le * (w * cosO / pSel);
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

// Russian roulette (Nori): after `minDepth` bounces continue with probability
// min(max(throughput) * eta^2, 0.99), where eta is the product of the relative IORs crossed,
// so that the 1/eta^2 radiance scaling of refraction does not end paths inside glass early.
// Returns false when the path ends; otherwise divides the throughput by the probability.
inline bool russianRoulette(Sampler& sampler, int bounces, Color3f& throughput, float eta) {
    if (bounces < 3) return true;
    float q = std::min(throughput.maxCoeff() * eta * eta, 0.99f);
    if (!(q > 0)) return false;
    if (sampler.next1D() >= q) return false;
    throughput = throughput / q;
    return true;
}

// The optional `maxDepth` property: the longest path in segments, camera segment included
// (1 = emitters seen directly, 2 = direct lighting, ...), -1 = unlimited (the default).
inline int readMaxDepth(const PropertyList& p) {
    int d = p.getInteger("maxDepth", -1);
    if (d < -1 || d == 0) p.fail("maxDepth", "must be -1 (unlimited) or a positive number of segments");
    return d;
}

}  // namespace tessera
