#include "tessera/render/geometry/emitter_triangles.h"

#include <algorithm>
#include <cmath>

#include "tessera/render/geometry/mesh.h"

namespace tessera {

namespace {

struct D3 {
    double x, y, z;
};
D3 load(const double* a) { return {a[0], a[1], a[2]}; }
double dot(const D3& a, const D3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
D3 cross(const D3& a, const D3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double norm1(const D3& a) { return std::abs(a.x) + std::abs(a.y) + std::abs(a.z); }

}  // namespace

std::unique_ptr<EmitterTriangles> EmitterTriangles::build(
    const std::vector<std::shared_ptr<Mesh>>& meshes) {
    size_t n = 0;
    for (const auto& m : meshes)
        if (m->emitter()) n += m->triangleCount();
    if (n > kMaxTriangles) return nullptr;
    auto t = std::make_unique<EmitterTriangles>();
    for (const auto& m : meshes) {
        if (!m->emitter()) continue;
        for (uint32_t f = 0; f < m->triangleCount(); ++f) {
            const uint32_t* v = m->triangle(f);
            t->add(m->position(v[0]), m->position(v[1]), m->position(v[2]));
        }
    }
    return t;
}

void EmitterTriangles::add(const Point3f& p0, const Point3f& p1, const Point3f& p2) {
    Tri t{};
    for (int a = 0; a < 3; ++a) {
        t.p0[a] = p0[a];
        t.e1[a] = double(p1[a]) - p0[a];
        t.e2[a] = double(p2[a]) - p0[a];
    }
    t.edges = norm1(load(t.e1)) + norm1(load(t.e2));
    t.reach = norm1(load(t.p0));
    tris_.push_back(t);
}

bool EmitterTriangles::mayHit(const Ray3f& ray) const {
    const D3 o{ray.o.x, ray.o.y, ray.o.z}, d{ray.d.x, ray.d.y, ray.d.z};
    const double dn = norm1(d), on = norm1(o);
    // A hit Embree reports on an edge, at a grazing angle or at the ray's ends lies inside
    // the margins (kSlack, kBarySlack); rays inside them are traced, none is dropped.
    for (const Tri& k : tris_) {
        const D3 p0 = load(k.p0), e1 = load(k.e1), e2 = load(k.e2);
        // Möller and Trumbore's test with its divisions by the determinant moved into the
        // bounds, in the order that rejects most rays soonest.
        const D3 pv = cross(d, e2);
        double det = dot(e1, pv);
        const D3 s{o.x - p0.x, o.y - p0.y, o.z - p0.z};
        const double reach = on + k.reach + norm1(s);
        const double mBary = kSlack * reach * k.edges * dn;
        // Nearly parallel to the triangle's plane: too close to call.
        if (std::abs(det) <= mBary) return true;
        const double sign = det < 0 ? -1.0 : 1.0;
        det *= sign;
        const double m = mBary + kBarySlack * det;
        // Each bound as the SIMD kernel checks it (emitter_kernels.cpp), so that a ray with a
        // NaN fails it alike.
        const double u = sign * dot(s, pv);
        if (!(u >= -m && u <= det + m)) continue;
        const D3 qv = cross(s, e1);
        const double v = sign * dot(d, qv);
        if (!(v >= -m && u + v <= det + 2 * m)) continue;
        const double t = sign * dot(e2, qv), mT = kSlack * reach * k.edges * k.edges;
        if (!(t >= double(ray.mint) * det - mT)) continue;
        if (!(!std::isfinite(ray.maxt) || t <= double(ray.maxt) * det + mT)) continue;
        return true;
    }
    return false;
}

}  // namespace tessera
