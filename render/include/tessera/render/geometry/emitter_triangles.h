// The triangles of a scene's emitting meshes, to answer cheaply whether a ray can reach one.
//
// A path's last segment counts only where its closest hit is an emitter (or, with a light at
// infinity, where it hits nothing). A ray that meets none of the emitters' triangles needs no
// closest-hit query then: for direct lighting that is most BSDF samples. The test is
// conservative, so that skipping the query changes no image: every ray whose hit Embree's
// watertight test puts on one of these triangles passes it, with margins above the float
// error of both computations (emitter_triangles.cpp); a ray that passes is traced as usual.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "tessera/render/core/ray.h"

namespace tessera {

class Mesh;

class EmitterTriangles {
public:
    // Emitting triangles above which no table is built: each test walks all of them, and past
    // a handful that costs as much as the BVH query it saves.
    static constexpr size_t kMaxTriangles = 16;

    // The table of the emitting meshes among `meshes` (possibly empty: then no ray can reach
    // an emitter's surface), or null where they have more than kMaxTriangles triangles.
    static std::unique_ptr<EmitterTriangles> build(
        const std::vector<std::shared_ptr<Mesh>>& meshes);

    void add(const Point3f& p0, const Point3f& p1, const Point3f& p2);

    // False only where the ray, within [ray.mint, ray.maxt], certainly meets no triangle.
    bool mayHit(const Ray3f& ray) const;

    // A triangle: its first vertex, its two edges from it, the sums of the edges' absolute
    // coordinates and of the vertex's (the scales of the test's rounding margins).
    struct Tri {
        double p0[3], e1[3], e2[3];
        double edges, reach;
    };
    const std::vector<Tri>& triangles() const { return tris_; }

    // The margins' unit, in the largest terms a float computation of the test combines: 64
    // float rounding errors, far above what Embree's float arithmetic or the double
    // arithmetic of the test can lose.
    static constexpr double kSlack = 64.0 * 0x1p-23;
    // The margin on barycentric coordinates beside it, relative to the determinant.
    static constexpr double kBarySlack = 1e-5;

private:
    std::vector<Tri> tris_;
};

// Rays for mayHit over SIMD lanes, one array per quantity, n entries used; every array holds
// at least n rounded up to a multiple of kEmitterRayPad entries (the kernel reads and writes
// whole vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kEmitterRayPad = 64;
struct EmitterRayLanes {
    enum In : uint8_t { kOX, kOY, kOZ, kDX, kDY, kDZ, kMint, kMaxt, kIns };
    enum Out : uint8_t { kMayHit, kOuts };  // 1 where mayHit, else 0
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
};

// mayHit of every lane (emitter_kernels.cpp), with the same double operations in the same
// order, so the same answers on every instruction set. False, having written nothing, where
// the CPU has no SIMD target the build compiled: the caller then asks one ray at a time.
bool mayHitLanes(const EmitterTriangles& t, const EmitterRayLanes& lanes);

}  // namespace tessera
