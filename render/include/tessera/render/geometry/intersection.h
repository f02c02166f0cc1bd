#pragma once

#include <bit>
#include <cmath>
#include <cstdint>

#include "tessera/render/core/frame.h"
#include "tessera/render/core/ray.h"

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
    Frame shFrame;  // shading frame (interpolated normals when the mesh has them)
    Normal3f ng;    // geometric normal, following the triangle's winding
    const Mesh* mesh = nullptr;
    uint32_t primIndex = 0;

    Vector3f toLocal(const Vector3f& d) const { return shFrame.toLocal(d); }
    Vector3f toWorld(const Vector3f& d) const { return shFrame.toWorld(d); }
    // The normal an area light on this surface emits along: the geometric normal oriented
    // like the shading normal (same convention as Mesh::samplePosition).
    Normal3f emitterNormal() const { return dot(ng, shFrame.n) < 0 ? -ng : ng; }
};

// gamma(n) of Higham / pbrt: bound on the relative error of n chained float operations.
constexpr float floatGamma(int n) {
    constexpr float eps = 0x1p-24f;
    return (n * eps) / (1 - n * eps);
}

// Error bound of a point computed as b0 p0 + b1 p1 + b2 p2 (barycentrics summing to 1).
inline Vector3f barycentricError(const Point3f& p0, const Point3f& p1, const Point3f& p2, float b0,
                                 float b1, float b2) {
    return (vabs(p0 * b0) + vabs(p1 * b1) + vabs(p2 * b2)) * floatGamma(7);
}

namespace detail {

// Multiplier on the bound. Embree's watertight test rounds the plane distance of the new
// origin at the scale of the triangle, which the edge-length floor in Accel covers: the
// stability suite sees 0 self-hits over 10^±8 down to a multiplier of 0.25 and hundreds
// of them at 0; 1 keeps that margin without pushing origins further than pbrt would.
inline constexpr float kErrorScale = 1.0f;

// A point known only by value (a light sample, a point light): bound its error like a
// barycentric combination of vertices of the same magnitude.
inline Vector3f magnitudeError(const Point3f& p) { return vabs(p) * floatGamma(7); }

// One ULP away from c in the direction of o's sign (c unchanged for o == 0): std::nextafter
// without its library call, for the finite values it is used on here (pbrt's NextFloatUp
// and NextFloatDown; -0 and +0 both step to the smallest denormal of o's sign).
inline float stepAway(float c, float o) {
    if (o == 0 || !std::isfinite(c)) return c;
    if (c == 0) return o > 0 ? 0x1p-149f : -0x1p-149f;
    uint32_t bits = std::bit_cast<uint32_t>(c);
    // Away from zero when c and o agree in sign, towards it otherwise.
    bits += ((c > 0) == (o > 0)) ? 1 : uint32_t(-1);
    return std::bit_cast<float>(bits);
}

}  // namespace detail

// Ray origin pushed off a surface along its geometric normal n by the projection of the
// hit point's error box onto n, then rounded away from the surface (pbrt-v4, "Robust
// Spawned Ray Origins"). The offset scales with the coordinates that produced the point,
// never a fixed epsilon, so it is right from 1e-8 to 1e8. `w` is the side to leave towards.
inline Point3f offsetRayOrigin(const Point3f& p, const Vector3f& pError, const Normal3f& n,
                               const Vector3f& w) {
    float d = dot(vabs(n), pError) * detail::kErrorScale;
    Vector3f offset = n * d;
    if (dot(w, n) < 0) offset = -offset;
    Point3f po = p + offset;
    // Round each component away from p, so that the rounding of the addition cannot undo it.
    po.x = detail::stepAway(po.x, offset.x);
    po.y = detail::stepAway(po.y, offset.y);
    po.z = detail::stepAway(po.z, offset.z);
    return po;
}

namespace detail {

// Normal on the side of the surface a ray towards d must start from (see spawnRay).
inline Normal3f leavingSide(const Intersection& its, const Vector3f& d) {
    const Normal3f& ng = its.ng;
    float gd = dot(ng, d);
    float gi = dot(ng, its.wi), si = dot(its.shFrame.n, its.wi), sd = dot(its.shFrame.n, d);
    if (gi * gd != 0 && si * sd != 0 && ((gi * gd > 0) != (si * sd > 0))) {
        Normal3f incoming = gi > 0 ? ng : -ng;
        return si * sd > 0 ? incoming : -incoming;
    }
    return gd >= 0 ? ng : -ng;
}

inline Ray3f segment(const Point3f& o, const Point3f& target, const Normal3f* targetNormal) {
    Point3f t = target;
    if (targetNormal)
        t = offsetRayOrigin(target, magnitudeError(target), *targetNormal, o - target);
    Vector3f dd = t - o;
    float len = norm(dd);
    if (!(len > 0) || !std::isfinite(len)) return Ray3f(o, Vector3f(0, 0, 1), 0.0f, 0.0f);
    // Both ends already sit off their surfaces; stopping a hair short of the target keeps a
    // point light lying exactly on a surface from being shadowed by it.
    return Ray3f(o, dd / len, 0.0f, len * (1.0f - 1e-5f));
}

}  // namespace detail

// Ray leaving the hit point in direction d (unit), offset to the right side of the surface.
// The side is the geometric one of d, except when the shading normal claims the opposite
// event (reflection where the geometry says transmission or vice versa): then the ray leaves
// from the side the light is physically on, so the surface itself blocks it instead of
// letting light leak through a wall whose shading normals disagree with its triangles.
inline Ray3f spawnRay(const Intersection& its, const Vector3f& d) {
    Normal3f n = detail::leavingSide(its, d);
    return Ray3f(offsetRayOrigin(its.p, its.pError, n, n), d, 0.0f, kInfinity);
}

// Shadow ray segment from the hit point to a target point, stopping short of both ends.
// With targetNormal (an area light sample) the target is offset off its own surface too.
inline Ray3f spawnRayTo(const Intersection& its, const Point3f& target,
                        const Normal3f* targetNormal = nullptr) {
    Normal3f n = detail::leavingSide(its, target - its.p);
    return detail::segment(offsetRayOrigin(its.p, its.pError, n, n), target, targetNormal);
}

// As above from a bare point and normal (error bound estimated from |p|).
inline Ray3f spawnRayTo(const Point3f& p, const Normal3f& ng, const Point3f& target,
                        const Normal3f* targetNormal) {
    Vector3f d = target - p;
    Normal3f n = dot(ng, d) >= 0 ? ng : -ng;
    return detail::segment(offsetRayOrigin(p, detail::magnitudeError(p), n, n), target,
                           targetNormal);
}

}  // namespace tessera
