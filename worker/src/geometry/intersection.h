#pragma once

#include "core/frame.h"
#include "core/ray.h"

namespace tessera {

class Mesh;

struct Intersection {
    float t = kInfinity;
    Point3f p;
    Point2f uv;
    Frame shFrame;   // shading frame (interpolated normals when the mesh has them)
    Frame geoFrame;  // geometric frame, normal following the triangle's winding
    const Mesh* mesh = nullptr;
    uint32_t primIndex = 0;

    Vector3f toLocal(const Vector3f& d) const { return shFrame.toLocal(d); }
    Vector3f toWorld(const Vector3f& d) const { return shFrame.toWorld(d); }
    // The normal an area light on this surface emits along: the geometric normal oriented
    // like the shading normal (same convention as Mesh::samplePosition).
    Normal3f emitterNormal() const {
        return dot(geoFrame.n, shFrame.n) < 0 ? -geoFrame.n : geoFrame.n;
    }
};

// Ray origin pushed off a surface along its geometric normal by a few ULPs of the position
// (Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection", Ray Tracing
// Gems ch. 6). Scale-invariant, unlike a fixed epsilon. `n` must point to the side the ray
// leaves towards.
Point3f offsetRayOrigin(const Point3f& p, const Normal3f& n);

// Ray leaving the hit point in direction d (unit), offset to the right side of the surface.
Ray3f spawnRay(const Intersection& its, const Vector3f& d);
// Shadow ray segment from the hit point to a target point, stopping short of both ends.
Ray3f spawnRayTo(const Intersection& its, const Point3f& target);
Ray3f spawnRayTo(const Point3f& p, const Normal3f& ng, const Point3f& target,
                 const Normal3f* targetNormal);

}  // namespace tessera
