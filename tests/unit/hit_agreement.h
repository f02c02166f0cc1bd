// Primary-ray hits of two acceleration structures of the same triangles, compared ray by
// ray. Embree promises the closest hit, not its bits: another BVH layout or another code
// path (ISA) may pick the other triangle of a shared edge, or round t, u and v differently.
// What it may not change is whether a ray hits and how far away: a ray that hits in one and
// misses in the other can only graze a silhouette, so such rays stay rare, and every ray both
// hit has the same distance within a float rounding bound, whichever triangle it found.
#pragma once

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "tessera/render/camera/camera.h"

namespace tessera::test {

struct PrimaryHit {
    bool hit = false;
    uint32_t geom = 0, prim = 0;  // the mesh's index in the scene, the triangle's in the mesh
    float t = 0, u = 0, v = 0;    // what the tracer reports (u, v: barycentrics of the hit)
};

// `perSide`^2 stratified rays per pixel through the camera, each traced by
// `trace(const Ray3f&) -> PrimaryHit`.
template <class Trace>
std::vector<PrimaryHit> primaryHits(const Camera& camera, int perSide, Trace trace) {
    std::vector<PrimaryHit> out;
    out.reserve(size_t(camera.width()) * camera.height() * perSide * perSide);
    for (int y = 0; y < camera.height(); ++y)
        for (int x = 0; x < camera.width(); ++x)
            for (int j = 0; j < perSide; ++j)
                for (int i = 0; i < perSide; ++i) {
                    Ray3f ray;
                    camera.sampleRay(ray,
                                     Point2f(x + (i + 0.5f) / perSide, y + (j + 0.5f) / perSide),
                                     Point2f(0.5f, 0.5f));
                    out.push_back(trace(ray));
                }
    return out;
}

struct HitAgreement {
    size_t rays = 0;
    size_t bothHit = 0;
    size_t hitMissDiffer = 0;  // one hit, the other missed
    size_t primDiffer = 0;     // both hit, different triangles
    size_t bitIdentical = 0;   // same triangle and the same bits of t, u and v (or both missed)
    double maxRelT = 0;        // max |t_a - t_b| / t over the rays both hit

    std::string summary() const {
        return fmt::format(
            "{} rays, {} hit both: {} bit-identical, {} hit/miss differ, {} other "
            "triangle, max relative t difference {:.3g}",
            rays, bothHit, bitIdentical, hitMissDiffer, primDiffer, maxRelT);
    }
};

inline bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

inline HitAgreement compareHits(const std::vector<PrimaryHit>& a,
                                const std::vector<PrimaryHit>& b) {
    HitAgreement r;
    r.rays = std::min(a.size(), b.size());
    for (size_t k = 0; k < r.rays; ++k) {
        const PrimaryHit &x = a[k], &y = b[k];
        if (x.hit != y.hit) {
            ++r.hitMissDiffer;
            continue;
        }
        if (!x.hit) {
            ++r.bitIdentical;
            continue;
        }
        ++r.bothHit;
        bool samePrim = x.geom == y.geom && x.prim == y.prim;
        if (!samePrim) ++r.primDiffer;
        if (samePrim && sameBits(x.t, y.t) && sameBits(x.u, y.u) && sameBits(x.v, y.v))
            ++r.bitIdentical;
        r.maxRelT = std::max(r.maxRelT,
                             std::abs(double(x.t) - y.t) / std::max(std::abs(double(x.t)), 1e-30));
    }
    return r;
}

}  // namespace tessera::test
