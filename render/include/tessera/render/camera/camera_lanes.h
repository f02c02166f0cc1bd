// Camera rays for many film positions at once over SIMD lanes, one array per quantity
// (Camera::sampleRays).
//
// The kernels compute each lane with the operations of the camera's sampleRay in the same
// order, compiled without contraction into fused multiply-adds, so that every lane's ray is
// the scalar one bit for bit on every instruction set.
#pragma once

#include <cstdint>

namespace tessera {

// Every array holds at least n rounded up to a multiple of kCameraRayPad entries (the kernels
// read and write whole vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kCameraRayPad = 64;

struct CameraRayLanes {
    // In: the film position in pixels.
    enum In : uint8_t { kFilmX, kFilmY, kIns };
    // Out: the ray's origin, direction, mint and maxt.
    enum Out : uint8_t { kOX, kOY, kOZ, kDX, kDY, kDZ, kMint, kMaxt, kOuts };
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
};

// What the perspective camera's rays depend on (perspective.cpp's sampleRay).
struct PerspectiveRayParams {
    float invWidth, invHeight, tanHalf, tanHalfY, nearClip, farClip;
    bool mirrored;   // film x runs over camera x from -1 to +1 (CameraConvention::Nori2015)
    double m[3][3];  // camera to world, linear part (row-major)
    float origin[3];
};

// The perspective camera's rays for every lane. False, having written nothing, where the CPU
// has no SIMD target the build compiled (Highway's scalar fallback).
bool perspectiveRays(const PerspectiveRayParams& p, const CameraRayLanes& lanes);

}  // namespace tessera
