#include "geometry/intersection.h"

#include <bit>
#include <cstring>

namespace tessera {

namespace {
constexpr float kOrigin = 1.0f / 32.0f;
constexpr float kFloatScale = 1.0f / 65536.0f;
constexpr float kIntScale = 256.0f;

float offsetComponent(float p, float n) {
    int32_t off = int32_t(kIntScale * n);
    int32_t bits = std::bit_cast<int32_t>(p);
    float pi = std::bit_cast<float>(bits + ((p < 0) ? -off : off));
    return std::abs(p) < kOrigin ? p + kFloatScale * n : pi;
}
}  // namespace

Point3f offsetRayOrigin(const Point3f& p, const Normal3f& n) {
    return {offsetComponent(p.x, n.x), offsetComponent(p.y, n.y), offsetComponent(p.z, n.z)};
}

Ray3f spawnRay(const Intersection& its, const Vector3f& d) {
    Normal3f n = dot(its.geoFrame.n, d) >= 0 ? its.geoFrame.n : -its.geoFrame.n;
    return Ray3f(offsetRayOrigin(its.p, n), d, 0.0f, kInfinity);
}

Ray3f spawnRayTo(const Point3f& p, const Normal3f& ng, const Point3f& target,
                 const Normal3f* targetNormal) {
    Vector3f d = target - p;
    Point3f o = offsetRayOrigin(p, dot(ng, d) >= 0 ? ng : -ng);
    Point3f t = target;
    if (targetNormal) t = offsetRayOrigin(target, dot(*targetNormal, d) <= 0 ? *targetNormal
                                                                             : -*targetNormal);
    Vector3f dd = t - o;
    float len = norm(dd);
    if (!(len > 0)) return Ray3f(o, Vector3f(0, 0, 1), 0.0f, 0.0f);
    // Both ends already sit off their surfaces; stopping a hair short of the target keeps a
    // point light lying exactly on a surface from being shadowed by it.
    return Ray3f(o, dd / len, 0.0f, len * (1.0f - 1e-5f));
}

Ray3f spawnRayTo(const Intersection& its, const Point3f& target) {
    return spawnRayTo(its.p, its.geoFrame.n, target, nullptr);
}

}  // namespace tessera
