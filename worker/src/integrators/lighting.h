// Small pieces every lighting integrator shares.
#pragma once

#include "bsdfs/bsdf.h"
#include "emitters/emitter.h"
#include "geometry/intersection.h"
#include "geometry/mesh.h"
#include "scene/scene.h"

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

inline float balanceHeuristic(float a, float b) {
    float s = a + b;
    return s > 0 ? a / s : 0.0f;
}

}  // namespace tessera
