#pragma once

#include "core/frame.h"
#include "core/ray.h"

namespace tessera {

class Mesh;

struct Intersection {
    float t = kInfinity;
    Point3f p;
    // Per-component bound on |p - exact hit point| from the float arithmetic that computed p
    // (pbrt-v4's conservative error analysis); zero when unknown.
    Vector3f pError;
    // Unit direction back along the ray that found this hit; zero when unknown.
    Vector3f wi;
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

// gamma(n) of Higham / pbrt: bound on the relative error of n chained float operations.
constexpr float floatGamma(int n) {
    constexpr float eps = 0x1p-24f;
    return (n * eps) / (1 - n * eps);
}

// Error bound of a point computed as b0 p0 + b1 p1 + b2 p2 (barycentrics summing to 1).
inline Vector3f barycentricError(const Point3f& p0, const Point3f& p1, const Point3f& p2,
                                 float b0, float b1, float b2) {
    return (vabs(p0 * b0) + vabs(p1 * b1) + vabs(p2 * b2)) * floatGamma(7);
}

// Ray origin pushed off a surface along its geometric normal n by the projection of the
// hit point's error box onto n, then rounded away from the surface (pbrt-v4, "Robust
// Spawned Ray Origins"). The offset scales with the coordinates that produced the point,
// never a fixed epsilon, so it is right from 1e-8 to 1e8. `w` is the side to leave towards.
Point3f offsetRayOrigin(const Point3f& p, const Vector3f& pError, const Normal3f& n,
                        const Vector3f& w);

// Ray leaving the hit point in direction d (unit), offset to the right side of the surface.
// The side is the geometric one of d, except when the shading normal claims the opposite
// event (reflection where the geometry says transmission or vice versa): then the ray leaves
// from the side the light is physically on, so the surface itself blocks it instead of
// letting light leak through a wall whose shading normals disagree with its triangles.
Ray3f spawnRay(const Intersection& its, const Vector3f& d);
// Shadow ray segment from the hit point to a target point, stopping short of both ends.
// With targetNormal (an area light sample) the target is offset off its own surface too.
Ray3f spawnRayTo(const Intersection& its, const Point3f& target,
                 const Normal3f* targetNormal = nullptr);
// As above from a bare point and normal (error bound estimated from |p|).
Ray3f spawnRayTo(const Point3f& p, const Normal3f& ng, const Point3f& target,
                 const Normal3f* targetNormal);

}  // namespace tessera
