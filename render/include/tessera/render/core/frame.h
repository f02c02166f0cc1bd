// Orthonormal frame whose z axis is a given unit normal; local shading space for BSDFs.
#pragma once

#include "tessera/render/core/vector.h"

namespace tessera {

// Duff et al., "Building an Orthonormal Basis, Revisited" (JCGT 2017): branch-free and
// continuous except at n.z = -1 exactly.
inline void coordinateSystem(const Vec3f& n, Vec3f& s, Vec3f& t) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float b = n.x * n.y * a;
    s = Vec3f(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    t = Vec3f(b, sign + n.y * n.y * a, -n.y);
}

struct Frame {
    Vec3f s, t, n;
    Frame() : s(1, 0, 0), t(0, 1, 0), n(0, 0, 1) {}
    explicit Frame(const Vec3f& normal) : n(normal) { coordinateSystem(n, s, t); }
    Vec3f toLocal(const Vec3f& v) const { return {dot(v, s), dot(v, t), dot(v, n)}; }
    Vec3f toWorld(const Vec3f& v) const { return s * v.x + t * v.y + n * v.z; }

    static float cosTheta(const Vec3f& v) { return v.z; }
    static float sinTheta2(const Vec3f& v) { return std::max(0.0f, 1.0f - v.z * v.z); }
    static float sinTheta(const Vec3f& v) { return std::sqrt(sinTheta2(v)); }
    static float tanTheta2(const Vec3f& v) {
        float c2 = v.z * v.z;
        return c2 > 0 ? std::max(0.0f, 1.0f - c2) / c2 : kInfinity;
    }
};

}  // namespace tessera
