// Continued rays for many vertices at once over SIMD lanes: spawnRay(its, its.toWorld(wo))
// (geometry/intersection.h), one array per quantity.
//
// spawnRays (spawn_kernels.cpp) computes each lane with the float operations of the scalar
// code in the same order, compiled without contraction into fused multiply-adds, so that every
// lane's ray is the scalar one bit for bit on every instruction set.
#pragma once

#include <cstdint>

namespace tessera {

// Every array holds at least n rounded up to a multiple of kSpawnPad entries (the kernels read
// and write whole vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kSpawnPad = 64;

struct SpawnLanes {
    // In: the vertex's hit record (Intersection: p, pError, ng, wi, the shading frame's s, t
    // and n) and the sampled direction in the shading frame.
    enum In : uint8_t {
        // clang-format off
        kPX, kPY, kPZ, kErrX, kErrY, kErrZ, kNgX, kNgY, kNgZ, kBackX, kBackY, kBackZ,
        kSX, kSY, kSZ, kTX, kTY, kTZ, kNX, kNY, kNZ, kWoX, kWoY, kWoZ,
        // clang-format on
        kIns
    };
    // Out: the ray's origin and direction (mint 0, maxt infinity).
    enum Out : uint8_t { kOX, kOY, kOZ, kDX, kDY, kDZ, kOuts };
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
};

// Computes every lane of `lanes`. False, having written nothing, where the CPU has no SIMD
// target the build compiled (Highway's scalar fallback): the caller then calls spawnRay.
bool spawnRays(const SpawnLanes& lanes);

}  // namespace tessera
