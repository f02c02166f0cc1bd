// Cases 2-4 of the suite (docs/stability.md): ray-origin offsets and watertightness, checked on the
// acceleration structure directly (Accel + spawnRay/spawnRayTo), with geometry generated here.
#include <gtest/gtest.h>

#include <array>
#include <random>

#include "harness.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/emitter_triangles.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/geometry/mesh.h"

namespace stab {
namespace {

// A mesh made from arrays, bypassing the OBJ loader (which would drop nothing here anyway).
class RawMesh final : public Mesh {
public:
    RawMesh(const std::vector<Point3f>& p, const std::vector<std::array<uint32_t, 3>>& f) {
        for (const Point3f& q : p) positions_.insert(positions_.end(), {q.x, q.y, q.z});
        positions_.push_back(0.0f);
        for (auto t : f) indices_.insert(indices_.end(), {t[0], t[1], t[2]});
    }
};

struct Rng {
    std::mt19937_64 g;
    explicit Rng(uint64_t s) : g(s) {}
    double uni(double a = 0, double b = 1) {
        return std::uniform_real_distribution<double>(a, b)(g);
    }
    Vector3f sphere() {
        double z = uni(-1, 1), phi = uni(0, 2 * M_PI), r = std::sqrt(std::max(0.0, 1 - z * z));
        return Vector3f(float(r * std::cos(phi)), float(r * std::sin(phi)), float(z));
    }
    // A unit direction on the side `side` (+1/-1) of normal n: uniform half of the time, else
    // grazing with sin(elevation) spread over 10^[-5, 0].
    Vector3f hemisphere(const Normal3f& n, float side) {
        Vector3f d = sphere();
        if (uni() < 0.5) {
            Vector3f t = normalize(d - n * dot(d, n));
            float e = float(std::pow(10.0, uni(-5, 0)));
            d = normalize(t * std::sqrt(std::max(0.0f, 1 - e * e)) + n * e);
        }
        return dot(d, n) * side >= 0 ? d : d - n * (2 * dot(d, n));
    }
};

float signedPow10(Rng& r, double lo, double hi) {
    return float((r.uni() < 0.5 ? -1 : 1) * std::pow(10.0, r.uni(lo, hi)));
}

// Random triangles, centres at ±10^[-8, 8] per coordinate: half of them small next to their
// distance from the origin (the hard case for offsets: few significant bits), half with an
// absolute size over 10^[-8, 8]. Only triangles the OBJ loader would keep; with saneAspect,
// only those whose height is at least 1e-3 of their first edge.
struct RandomTriangles {
    std::vector<Point3f> p;
    std::vector<std::array<uint32_t, 3>> f;
    std::vector<float> centre;  // the largest coordinate of each triangle's centre, in size
};
RandomTriangles randomTriangles(Rng& rng, int count, bool saneAspect) {
    RandomTriangles t;
    while (int(t.f.size()) < count) {
        Point3f c(signedPow10(rng, -8, 8), signedPow10(rng, -8, 8), signedPow10(rng, -8, 8));
        float cmax = std::max({std::abs(c.x), std::abs(c.y), std::abs(c.z)});
        float s = rng.uni() < 0.5 ? cmax * float(std::pow(10.0, rng.uni(-5, 0)))
                                  : float(std::pow(10.0, rng.uni(-8, 8)));
        Point3f v[3];
        for (auto& q : v)
            q = c +
                Vector3f(float(rng.uni(-1, 1)), float(rng.uni(-1, 1)), float(rng.uni(-1, 1))) * s;
        Vector3f cr = cross(v[1] - v[0], v[2] - v[0]);
        if (!(squaredNorm(cr) > 0) || !cr.isFinite()) continue;
        if (saneAspect && norm(cr) < 1e-3f * squaredNorm(v[1] - v[0])) continue;
        uint32_t o = uint32_t(t.p.size());
        t.p.insert(t.p.end(), {v[0], v[1], v[2]});
        t.f.push_back({o, o + 1, o + 2});
        t.centre.push_back(cmax / std::max({norm(v[1] - v[0]), norm(v[2] - v[0])}));
    }
    return t;
}

TEST(Geometry, ReintersectionRandomTriangles) {
    Rng rng(0x5eed0002);
    const int kTris = 4000, kRays = 12;
    auto [p, f, centre] = randomTriangles(rng, kTris, true);
    std::vector<float> size;
    size.reserve(f.size());
    for (const auto& t : f)
        size.push_back(
            std::max({norm(p[t[1]] - p[t[0]]), norm(p[t[2]] - p[t[0]]), norm(p[t[2]] - p[t[1]])}));
    RawMesh mesh(p, f);
    Accel accel;
    accel.addMesh(&mesh);
    accel.build();

    uint64_t tested = 0, selfHits = 0, shadowSelf = 0, notHit = 0;
    for (uint32_t i = 0; i < uint32_t(f.size()); ++i) {
        Point3f v0 = p[f[i][0]], v1 = p[f[i][1]], v2 = p[f[i][2]];
        Normal3f n = normalize(cross(v1 - v0, v2 - v0));
        for (int k = 0; k < kRays; ++k) {
            double b1 = rng.uni(), b2 = rng.uni();
            if (b1 + b2 > 1) b1 = 1 - b1, b2 = 1 - b2;
            Point3f q = v0 * float(1 - b1 - b2) + v1 * float(b1) + v2 * float(b2);
            float side = rng.uni() < 0.5 ? 1.0f : -1.0f;
            Vector3f w = -rng.hemisphere(n, side);  // arrives from `side`
            Ray3f ray(q - w * (4 * size[i]), w);
            Intersection its;
            if (!accel.intersect(ray, its) || its.primIndex != i) {
                ++notHit;  // another triangle in the way: not a test of this one
                continue;
            }
            for (float out : {side, -side}) {  // reflected and transmitted continuations
                Vector3f d = rng.hemisphere(n, out);
                Intersection h;
                ++tested;
                if (accel.intersect(spawnRay(its, d), h) && h.primIndex == i) ++selfHits;
                Ray3f sr = spawnRayTo(its, its.p + d * (2 * size[i]));
                if (accel.occluded(sr) && accel.intersect(sr, h) && h.primIndex == i) ++shadowSelf;
            }
        }
    }
    Row r;
    r.caseId = "2 re-intersection, 10^±8";
    r.expected = "0 self-hits";
    r.measured =
        fmt::format("{} of {} spawned, {} of {} shadow rays", selfHits, tested, shadowSelf, tested);
    r.tolerance = "0";
    r.pass = selfHits == 0 && shadowSelf == 0 && tested >= 40000;
    record(r);
    EXPECT_EQ(selfHits, 0u);
    EXPECT_EQ(shadowSelf, 0u);
    EXPECT_GE(tested, 40000u) << notHit << " primary rays were blocked";
}

// UV sphere of radius r around the origin, outward winding.
std::pair<std::vector<Point3f>, std::vector<std::array<uint32_t, 3>>> uvSphere(float r) {
    const int nu = 48, nv = 24;
    std::vector<Point3f> p;
    std::vector<std::array<uint32_t, 3>> f;
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i < nu; ++i) {
            double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
            p.push_back(Point3f(float(std::sin(th) * std::cos(ph)),
                                float(std::sin(th) * std::sin(ph)), float(std::cos(th))) *
                        r);
        }
    auto id = [&](int i, int j) { return uint32_t(j * nu + (i % nu)); };
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            if (j > 0) f.push_back({id(i, j), id(i, j + 1), id(i + 1, j)});
            if (j + 1 < nv) f.push_back({id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)});
        }
    return {p, f};
}

TEST(Geometry, ConcentricSpheres) {
    for (float R : {1e-3f, 1.0f, 1e3f}) {
        auto [po, fo] = uvSphere(R);
        auto [pi, fi] = uvSphere(R * (1 - 4e-5f));
        RawMesh outer(po, fo), inner(pi, fi);
        Accel accel;
        accel.addMesh(&outer);
        accel.addMesh(&inner);
        accel.build();
        Rng rng(0x5eed0003);
        uint64_t tested = 0, wrong = 0;
        const int kRays = 20000;
        for (int k = 0; k < kRays; ++k) {
            // Inwards: through the outer shell, which must be left for the inner one.
            Vector3f w = rng.sphere();
            Point3f aim = rng.sphere() * (0.9f * R * float(rng.uni()));
            Ray3f ray(aim - w * (3 * R), w);
            Intersection its, h;
            if (accel.intersect(ray, its) && its.mesh == &outer) {
                ++tested;
                if (!accel.intersect(spawnRay(its, w), h) || h.mesh != &inner) ++wrong;
            }
            // Outwards: from inside the inner sphere across the gap to the outer one.
            Ray3f out(aim, w);
            if (accel.intersect(out, its) && its.mesh == &inner) {
                ++tested;
                if (!accel.intersect(spawnRay(its, w), h) || h.mesh != &outer) ++wrong;
            }
        }
        Row r;
        r.caseId = fmt::format("3 concentric spheres R={}", fmtf(R));
        r.expected = "gap 4e-5 R crossed";
        r.measured = fmt::format("{} wrong of {}", wrong, tested);
        r.tolerance = "0";
        r.pass = wrong == 0 && tested >= uint64_t(kRays);
        record(r);
        EXPECT_EQ(wrong, 0u) << "R = " << R;
        EXPECT_GE(tested, uint64_t(kRays));
    }
}

// Two triangles sharing the diagonal of a planar quad whose coordinates are exact binary
// fractions (so the quad is exactly planar at every scale and translation used). Rays are
// aimed at the shared edge, many of them grazing or running almost along it; a ray counts
// as a hole only if, intersected in double precision with the plane, it crosses the quad
// well inside (1e-3 of its size from the border) and Embree still reports no hit.
TEST(Geometry, SharedEdgeNoHoles) {
    struct V {
        float s;
        Vector3f t;
        const char* name;
    };
    for (V v : {V{1, {0, 0, 0}, "scale 1"}, V{0x1p-13f, {0, 0, 0}, "scale 2^-13"},
                V{0x1p13f, {0, 0, 0}, "scale 2^13"}, V{1, {1e4f, -1e4f, 1e4f}, "at 1e4"}}) {
        // Plane z = 0.25 x - 0.125 y.
        std::vector<Point3f> p = {Point3f(0, 0, 0), Point3f(1, 0, 0.25f), Point3f(1, 1, 0.125f),
                                  Point3f(0, 1, -0.125f)};
        for (auto& q : p) q = q * v.s + v.t;
        RawMesh mesh(p, {{0, 1, 2}, {0, 2, 3}});
        Accel accel;
        accel.addMesh(&mesh);
        accel.build();
        Rng rng(0x5eed0004);
        uint64_t holes = 0, counted = 0;
        const int kRays = 50000;
        Normal3f n = normalize(Vector3f(-0.25f, 0.125f, 1));
        Vector3f e = normalize(p[2] - p[0]);
        for (int k = 0; k < kRays; ++k) {
            float u = float(rng.uni(0.05, 0.95));
            Point3f q = p[0] + (p[2] - p[0]) * u;  // on the shared edge (up to rounding)
            Vector3f w = -rng.hemisphere(n, rng.uni() < 0.5 ? 1.0f : -1.0f);
            if (k % 4 == 0) {  // almost along the edge
                float s = float(std::pow(10.0, rng.uni(-5, -1)));
                w = normalize(e * (rng.uni() < 0.5 ? 1.0f : -1.0f) + n * s * (k % 8 ? 1.f : -1.f) +
                              cross(n, e) * s * float(rng.uni(-1, 1)));
            }
            Ray3f ray(q - w * (2 * v.s), w);
            // Exact-ish crossing of the float ray with the plane, in quad coordinates (x, y).
            double ox = ray.o.x - v.t.x, oy = ray.o.y - v.t.y, oz = ray.o.z - v.t.z;
            double dx = ray.d.x, dy = ray.d.y, dz = ray.d.z, S = v.s;
            double num = 0.25 * ox - 0.125 * oy - oz, den = dz - 0.25 * dx + 0.125 * dy;
            if (std::abs(den) < 1e-9) continue;
            double t = num / den;
            double x = (ox + t * dx) / S, y = (oy + t * dy) / S;
            if (!(t > 0) || x < 1e-3 || x > 1 - 1e-3 || y < 1e-3 || y > 1 - 1e-3) continue;
            ++counted;
            Intersection its;
            if (!accel.intersect(ray, its)) ++holes;
        }
        Row r;
        r.caseId = fmt::format("4 shared edge, {}", v.name);
        r.expected = "0 holes";
        r.measured = fmt::format("{} of {} rays", holes, counted);
        r.tolerance = "0";
        r.pass = holes == 0 && counted > uint64_t(kRays) / 2;
        record(r);
        EXPECT_EQ(holes, 0u) << v.name;
        EXPECT_GT(counted, uint64_t(kRays) / 2) << v.name;
    }
}

// A closed axis-aligned box (the Cornell box's walls: every bounding box in its BVH is flat
// along one axis) seen from inside. Rays from interior points aim at points on its edges and
// corners (up to rounding), where two or three walls meet; none may leave the box. Traced one
// at a time and as packets, the two ways the renderer traces rays.
TEST(Geometry, ClosedBoxNoLeaks) {
    struct V {
        float s;
        Vector3f t;
        const char* name;
    };
    const int kRays = 50000;
    for (V v : {V{1, {0, 0, 0}, "scale 1"}, V{0x1p-13f, {0, 0, 0}, "scale 2^-13"},
                V{0x1p13f, {0, 0, 0}, "scale 2^13"}, V{1, {1e4f, -1e4f, 1e4f}, "at 1e4"}}) {
        MeshData box;
        auto P = [&](float x, float y, float z) { return Point3f(x, y, z) * v.s + v.t; };
        box.addQuad(P(0, 0, 0), P(1, 0, 0), P(1, 1, 0), P(0, 1, 0));
        box.addQuad(P(0, 0, 1), P(0, 1, 1), P(1, 1, 1), P(1, 0, 1));
        box.addQuad(P(0, 0, 0), P(0, 1, 0), P(0, 1, 1), P(0, 0, 1));
        box.addQuad(P(1, 0, 0), P(1, 0, 1), P(1, 1, 1), P(1, 1, 0));
        box.addQuad(P(0, 0, 0), P(0, 0, 1), P(1, 0, 1), P(1, 0, 0));
        box.addQuad(P(0, 1, 0), P(1, 1, 0), P(1, 1, 1), P(0, 1, 1));
        RawMesh mesh(box.p, box.f);
        Accel accel;
        accel.addMesh(&mesh);
        accel.build();
        Rng rng(0x5eed0005);
        std::vector<Ray3f> rays(kRays);
        for (Ray3f& ray : rays) {
            // A point on one of the 12 edges (two coordinates 0 or 1), or a corner.
            float c[3];
            const int along = int(rng.uni(0, 3)) % 3;
            for (int a = 0; a < 3; ++a) c[a] = rng.uni() < 0.5 ? 0.0f : 1.0f;
            if (rng.uni() < 0.9) c[along] = float(rng.uni());
            Point3f target = P(c[0], c[1], c[2]);
            Point3f o = P(float(rng.uni(0.01, 0.99)), float(rng.uni(0.01, 0.99)),
                          float(rng.uni(0.01, 0.99)));
            ray = Ray3f(o, normalize(target - o));
        }
        std::vector<uint32_t> lanes(rays.size());
        for (uint32_t i = 0; i < lanes.size(); ++i) lanes[i] = i;
        std::vector<RayHit> hits(rays.size());
        accel.intersect(rays.data(), lanes.data(), uint32_t(lanes.size()), false, hits.data());
        uint64_t single = 0, packet = 0;
        for (size_t i = 0; i < rays.size(); ++i) {
            Intersection its;
            single += !accel.intersect(rays[i], its);
            packet += !hits[i].found();
        }
        Row r;
        r.caseId = fmt::format("4 closed box, edges and corners, {}", v.name);
        r.expected = "0 leaks";
        r.measured = fmt::format("{} single, {} in packets, of {} rays", single, packet, kRays);
        r.tolerance = "0";
        r.pass = single == 0 && packet == 0;
        record(r);
        EXPECT_EQ(single, 0u) << v.name;
        EXPECT_EQ(packet, 0u) << v.name;
    }
}

// The wavefront core skips the closest-hit query of a last path segment that cannot meet an
// emitter (geometry/emitter_triangles.h); that must change no image, so every ray Embree hits
// a triangle with must pass the triangle's test. Random triangles as in case 2; rays aimed
// at barycentric points near the edges and vertices (inside and out by 10^[-8, -2]) or
// anywhere within 1.5 triangle sizes, from origins 10^[-6, 2] triangle sizes away (many
// grazing), with an unbounded or a finite maxt ending within 10^-6 of the target.
TEST(Geometry, EmitterTestKeepsEveryHit) {
    Rng rng(0x5eed0005);
    const int kTris = 2000, kRays = 80;
    const auto [p, f, centre] = randomTriangles(rng, kTris, false);
    RawMesh mesh(p, f);
    Accel accel;
    accel.addMesh(&mesh);
    accel.build();

    // Clear misses: aimed at least 0.05 (barycentric) outside a compact triangle, at more than
    // 6 degrees from its plane, from at most 10 of its sizes away. Far from the origin
    // against its size, or grazing, a triangle's test has to let more rays through.
    uint64_t hits = 0, dropped = 0, misses = 0, rejected = 0, clear = 0, clearRejected = 0;
    for (uint32_t i = 0; i < uint32_t(f.size()); ++i) {
        const Point3f v0 = p[f[i][0]], v1 = p[f[i][1]], v2 = p[f[i][2]];
        EmitterTriangles table;
        table.add(v0, v1, v2);
        const Normal3f n = normalize(cross(v1 - v0, v2 - v0));
        const float size = std::max({norm(v1 - v0), norm(v2 - v0), norm(v2 - v1)});
        for (int k = 0; k < kRays; ++k) {
            double b1 = rng.uni(-0.5, 1.5), b2 = rng.uni(-0.5, 1.5);
            if (k % 2 == 0) {  // near an edge or a vertex, on either side
                const double off = (rng.uni() < 0.5 ? -1 : 1) * std::pow(10.0, rng.uni(-8, -2));
                const double along = rng.uni() < 0.2 ? 0.0 : rng.uni();
                switch (k / 2 % 3) {
                    case 0: b1 = along, b2 = off; break;
                    case 1: b1 = off, b2 = along; break;
                    default: b1 = (1 - along) - off / 2, b2 = along - off / 2; break;
                }
            }
            const Point3f q = v0 * float(1 - b1 - b2) + v1 * float(b1) + v2 * float(b2);
            const Vector3f w = -rng.hemisphere(n, rng.uni() < 0.5 ? 1.0f : -1.0f);
            const double lg = rng.uni(-6, 2);
            const float dist = size * float(std::pow(10.0, lg));
            Ray3f ray(q - w * dist, w);
            const bool isClear = centre[i] < 10 && std::min({b1, b2, 1 - b1 - b2}) < -0.05 &&
                                 std::abs(dot(w, n)) > 0.1f && lg < 1;
            if (rng.uni() < 0.5) ray.maxt = dist * float(1 + rng.uni(-1e-6, 1e-6));
            Intersection its;
            const bool hit = accel.intersect(ray, its);
            if (hit && its.primIndex == i) {
                ++hits;
                if (!table.mayHit(ray)) ++dropped;
            } else if (!hit) {
                ++misses;
                const bool skip = !table.mayHit(ray);
                rejected += skip;
                clear += isClear;
                clearRejected += isClear && skip;
            }
        }
    }
    Row r;
    r.caseId = "4 emitter test before a last segment's query";
    r.expected = "0 hits dropped, 99% of clear misses skipped";
    r.measured =
        fmt::format("{} of {} hits dropped; {} of {} clear misses skip the query ({} of {} misses)",
                    dropped, hits, clearRejected, clear, rejected, misses);
    r.tolerance = "0";
    r.pass = dropped == 0 && hits >= 20000 && clear >= 1000 && clearRejected * 100 >= clear * 99;
    record(r);
    EXPECT_EQ(dropped, 0u);
    EXPECT_GE(hits, 20000u);
    // The test can fail: a ray that clearly meets nothing skips its query.
    EXPECT_GE(clear, 1000u);
    EXPECT_GE(clearRejected * 100, clear * 99);
}

}  // namespace
}  // namespace stab
