#include "geometry/intersection.h"

#include <bit>
#include <cmath>
#include <cstdint>

namespace tessera {

namespace {

// Multiplier on the bound. Embree's watertight test rounds the plane distance of the new
// origin at the scale of the triangle, which the edge-length floor in Accel covers: the
// stability suite sees 0 self-hits over 10^±8 down to a multiplier of 0.25 and hundreds
// of them at 0; 1 keeps that margin without pushing origins further than pbrt would.
constexpr float kErrorScale = 1.0f;

// A point known only by value (a light sample, a point light): bound its error like a
// barycentric combination of vertices of the same magnitude.
Vector3f magnitudeError(const Point3f& p) { return vabs(p) * floatGamma(7); }

// Normal on the side of the surface a ray towards d must start from (see spawnRay).
Normal3f leavingSide(const Intersection& its, const Vector3f& d) {
    const Normal3f& ng = its.geoFrame.n;
    float gd = dot(ng, d);
    float gi = dot(ng, its.wi), si = dot(its.shFrame.n, its.wi), sd = dot(its.shFrame.n, d);
    if (gi * gd != 0 && si * sd != 0 && ((gi * gd > 0) != (si * sd > 0))) {
        Normal3f incoming = gi > 0 ? ng : -ng;
        return si * sd > 0 ? incoming : -incoming;
    }
    return gd >= 0 ? ng : -ng;
}

Ray3f segment(const Point3f& o, const Point3f& target, const Normal3f* targetNormal) {
    Point3f t = target;
    if (targetNormal) t = offsetRayOrigin(target, magnitudeError(target), *targetNormal, o - target);
    Vector3f dd = t - o;
    float len = norm(dd);
    if (!(len > 0) || !std::isfinite(len)) return Ray3f(o, Vector3f(0, 0, 1), 0.0f, 0.0f);
    // Both ends already sit off their surfaces; stopping a hair short of the target keeps a
    // point light lying exactly on a surface from being shadowed by it.
    return Ray3f(o, dd / len, 0.0f, len * (1.0f - 1e-5f));
}

}  // namespace

namespace {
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
}  // namespace

Point3f offsetRayOrigin(const Point3f& p, const Vector3f& pError, const Normal3f& n,
                        const Vector3f& w) {
    float d = dot(vabs(n), pError) * kErrorScale;
    Vector3f offset = n * d;
    if (dot(w, n) < 0) offset = -offset;
    Point3f po = p + offset;
    // Round each component away from p, so that the rounding of the addition cannot undo it.
    po.x = stepAway(po.x, offset.x);
    po.y = stepAway(po.y, offset.y);
    po.z = stepAway(po.z, offset.z);
    return po;
}

Ray3f spawnRay(const Intersection& its, const Vector3f& d) {
    Normal3f n = leavingSide(its, d);
    return Ray3f(offsetRayOrigin(its.p, its.pError, n, n), d, 0.0f, kInfinity);
}

Ray3f spawnRayTo(const Intersection& its, const Point3f& target, const Normal3f* targetNormal) {
    Normal3f n = leavingSide(its, target - its.p);
    return segment(offsetRayOrigin(its.p, its.pError, n, n), target, targetNormal);
}

Ray3f spawnRayTo(const Point3f& p, const Normal3f& ng, const Point3f& target,
                 const Normal3f* targetNormal) {
    Vector3f d = target - p;
    Normal3f n = dot(ng, d) >= 0 ? ng : -ng;
    return segment(offsetRayOrigin(p, magnitudeError(p), n, n), target, targetNormal);
}

}  // namespace tessera
