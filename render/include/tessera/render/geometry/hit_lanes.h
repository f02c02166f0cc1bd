// Hit records for many hits at once over SIMD lanes: what Accel::fill computes from a hit's
// triangle, barycentrics and ray (position and its error bound, geometric normal, shading
// frame), one array per quantity. The caller gathers each lane's triangle (its vertices, and
// its vertex normals where the mesh has them) and sets the rest of the Intersection (t, wi,
// uv, mesh, primIndex) itself.
//
// fillHits (hit_kernels.cpp) computes each lane with the float operations of Accel::fill in
// the same order, compiled without contraction into fused multiply-adds, so that every lane's
// result is Accel::fill's bit for bit on every instruction set.
#pragma once

#include <cstdint>

namespace tessera {

// Every array holds at least n rounded up to a multiple of kHitPad entries (the kernels read
// and write whole vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kHitPad = 64;

struct HitLanes {
    // In: the triangle's vertices; its vertex normals (read only where hasNormals); the ray's
    // origin and direction; the hit's barycentrics u, v; 1 where the mesh has vertex normals,
    // else 0.
    enum In : uint8_t {
        // clang-format off
        kP0X, kP0Y, kP0Z, kP1X, kP1Y, kP1Z, kP2X, kP2Y, kP2Z,
        kN0X, kN0Y, kN0Z, kN1X, kN1Y, kN1Z, kN2X, kN2Y, kN2Z,
        kOX, kOY, kOZ, kDX, kDY, kDZ, kU, kV, kHasNormals,
        // clang-format on
        kIns
    };
    // Out: Intersection's p, pError, ng and shading frame s, t, n.
    enum Out : uint8_t {
        // clang-format off
        kPX, kPY, kPZ, kErrX, kErrY, kErrZ, kNgX, kNgY, kNgZ,
        kSX, kSY, kSZ, kTX, kTY, kTZ, kNX, kNY, kNZ,
        // clang-format on
        kOuts
    };
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
};

// Computes every lane of `lanes`. False, having written nothing, where the CPU has no SIMD
// target the build compiled (Highway's scalar fallback): the caller then calls Accel::fill.
bool fillHits(const HitLanes& lanes);

}  // namespace tessera
