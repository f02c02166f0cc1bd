// Light source. Sampling is with respect to solid angle at the reference point.
#pragma once

#include "tessera/render/core/ray.h"
#include "tessera/render/core/vector.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class Mesh;

struct EmitterQueryRecord {
    Point3f ref;     // the point being lit
    Point3f p;       // point on the emitter (for emitters at infinity: far along -wi... unused)
    Normal3f n;      // emitter surface normal at p
    Vector3f wi;     // unit direction from ref towards the emitter
    float dist = 0;  // distance from ref to p (infinity for emitters at infinity)
    float pdf = 0;   // solid-angle density at ref (0 for delta emitters: see isDelta)

    EmitterQueryRecord() = default;
    explicit EmitterQueryRecord(const Point3f& r) : ref(r) {}
    EmitterQueryRecord(const Point3f& r, const Point3f& p_, const Normal3f& n_)
        : ref(r), p(p_), n(n_) {
        Vector3f d = p - ref;
        dist = norm(d);
        wi = dist > 0 ? d / dist : Vector3f(0, 0, 1);
    }
};

class Emitter : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Emitter;
    ObjectType objectType() const override { return kObjectType; }

    // Samples a point/direction as seen from rec.ref; fills p, n, wi, dist, pdf and returns
    // radiance / pdf (for delta lights: intensity / dist^2). Zero when nothing was sampled.
    virtual Color3f sample(EmitterQueryRecord& rec, const Point2f& sample) const = 0;
    // Radiance arriving at rec.ref from direction rec.wi, leaving the emitter at rec.p.
    virtual Color3f eval(const EmitterQueryRecord& rec) const = 0;
    // Solid-angle density of sample() choosing rec (p, n, wi, dist set).
    virtual float pdf(const EmitterQueryRecord& rec) const = 0;
    // Point lights: cannot be hit, only sampled.
    virtual bool isDelta() const { return false; }
    // Lights at infinity: seen by rays that escape the scene.
    virtual bool isInfinite() const { return false; }
    // An area light of uniform radiance on its mesh: that radiance, for the batched light
    // sampling of area_light_table.h, which samples such lights as sample() does. Else null.
    virtual const Color3f* uniformAreaRadiance() const { return nullptr; }
    // Total emitted power (for statistics and tests); zero if unknown.
    virtual Color3f power() const { return Color3f(0.0f); }

    // Area lights belong to a mesh; the mesh calls this when the emitter is nested in it.
    virtual void setMesh(const Mesh* mesh) { mesh_ = mesh; }
    const Mesh* mesh() const { return mesh_; }

protected:
    const Mesh* mesh_ = nullptr;
};

}  // namespace tessera
