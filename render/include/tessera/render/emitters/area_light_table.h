// The scene's emitters as flat arrays, for light sampling over SIMD lanes: one emitter picked
// uniformly, a triangle of its mesh by area, a point uniformly in the triangle, as
// Scene::sampleEmitter, Emitter::sample and Mesh::samplePosition do for one lane at a time.
//
// A table exists only where every emitter is an area light of uniform radiance
// (Emitter::uniformAreaRadiance) whose triangles each emit along one normal
// (Mesh::fixedEmitterNormal), and their triangles together stay within kMaxTriangles. Every
// other scene samples its lights one lane at a time (lighting.h's sampleLight).
//
// sampleAreaLights (area_light_kernels.cpp) computes each lane with the same float operations
// in the same order as the scalar code, compiled without contraction into fused multiply-adds,
// so that every lane's result is the scalar one bit for bit on every instruction set.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "tessera/render/emitters/emitter.h"

namespace tessera {

class AreaLightTable {
public:
    // Triangles of all emitters together above which no table is built: past it the copy of
    // their vertices would cost more memory than batching saves time.
    static constexpr size_t kMaxTriangles = size_t(1) << 16;

    // The table of these emitters, or null where one of them does not qualify.
    static std::unique_ptr<AreaLightTable> build(
        const std::vector<std::shared_ptr<Emitter>>& emitters);

    uint32_t emitterCount() const { return uint32_t(pdfArea.size()); }
    size_t memoryBytes() const;

    // Per emitter: its first triangle in the triangle arrays, its triangle count (1 for a
    // light that samples nothing, pointing at a zero triangle), its first CDF entry, whether
    // it has an area to sample (1) or not (0), 1 / its area, and its radiance.
    std::vector<int32_t> firstTriangle, triangleCount, firstCdf, hasArea;
    std::vector<float> pdfArea, radianceR, radianceG, radianceB;
    // Per triangle: its vertices and the normal it emits along.
    std::vector<float> p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z, nx, ny, nz;
    // Per triangle: the triangle of the same emitter that the area search settles on when it
    // lands here (DiscretePDF::settle), as an index within the emitter.
    std::vector<int32_t> settled;
    // Per emitter, triangleCount + 1 entries: its normalised area CDF.
    std::vector<float> cdf;
    // The largest triangle count: the area search takes log2 of it steps.
    int32_t maxTriangles = 1;
};

// Lanes of light samples, one array per quantity, n entries used; every array holds at least
// n rounded up to a multiple of kAreaLightPad entries (the kernels read and write whole
// vectors; what lies past n is ignored and may be overwritten).
inline constexpr uint32_t kAreaLightPad = 64;
struct AreaLightLanes {
    // In: the lit point's hit record (Intersection: p, pError, ng, wi, the shading frame's s, t
    // and n), then the emitter selection number and the point's two numbers.
    enum In : uint8_t {
        // clang-format off
        kPX, kPY, kPZ, kErrX, kErrY, kErrZ, kNgX, kNgY, kNgZ, kBackX, kBackY, kBackZ,
        kSX, kSY, kSZ, kTX, kTY, kTZ, kNX, kNY, kNZ, kUSelect, kU0, kU1,
        // clang-format on
        kIns
    };
    // Out: EmitterQueryRecord's p, n, wi, dist and pdf; radiance / pdf; wi in the shading
    // frame (the BSDF query's wo); the shadow segment spawnRayTo(its, p, &n) makes (origin,
    // direction, maxt; mint 0).
    enum Out : uint8_t {
        // clang-format off
        kLightPX, kLightPY, kLightPZ, kLightNX, kLightNY, kLightNZ, kWiX, kWiY, kWiZ, kDist,
        kPdf, kLeR, kLeG, kLeB, kWoX, kWoY, kWoZ, kOriginX, kOriginY, kOriginZ, kDirX, kDirY,
        kDirZ, kMaxt,
        // clang-format on
        kOuts
    };
    uint32_t n = 0;
    const float* in[kIns] = {};
    float* out[kOuts] = {};
    // Whether the sample can carry light (1) or not (0, the outputs unspecified), as
    // Emitter::sample's non-zero.
    int32_t* ok = nullptr;
};

// Samples every lane of `lanes` from table t. False, having written nothing, where the CPU
// has no SIMD target the build compiled (Highway's scalar fallback): the caller then samples
// one lane at a time.
bool sampleAreaLights(const AreaLightTable& t, const AreaLightLanes& lanes);

}  // namespace tessera
