// warp.h's cosine-weighted hemisphere for many sample pairs at once over SIMD lanes, one array
// per quantity (the diffuse BSDF's batched sampling).
//
// The kernel computes each lane with the operations of warp::squareToCosineHemisphere in the
// same order, compiled without contraction into fused multiply-adds, so that every lane's
// direction is the scalar one bit for bit on every instruction set.
#pragma once

#include <cstdint>

namespace tessera {

// Every array holds at least n rounded up to a multiple of kWarpLanePad entries (the kernel
// reads and writes whole vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kWarpLanePad = 64;

struct CosineHemisphereLanes {
    // In: the sample pair in [0, 1)².
    enum In : uint8_t { kU0, kU1, kIns };
    // Out: the direction in the local frame (z the normal).
    enum Out : uint8_t { kX, kY, kZ, kOuts };
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
};

// squareToCosineHemisphere of every lane. False, having written nothing, where the CPU has no
// SIMD target the build compiled (Highway's scalar fallback).
bool cosineHemisphereLanes(const CosineHemisphereLanes& lanes);

}  // namespace tessera
