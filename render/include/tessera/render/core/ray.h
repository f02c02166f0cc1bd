#pragma once

#include "tessera/render/core/vector.h"

namespace tessera {

struct Ray3f {
    Point3f o;
    Vector3f d;
    float mint = 0.0f;
    float maxt = kInfinity;
    Ray3f() = default;
    Ray3f(const Point3f& o_, const Vector3f& d_, float mint_ = 0.0f, float maxt_ = kInfinity)
        : o(o_), d(d_), mint(mint_), maxt(maxt_) {}
    Point3f operator()(float t) const { return o + d * t; }
};

}  // namespace tessera
