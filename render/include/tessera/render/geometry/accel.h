// Embree 3 acceleration structure over all meshes of a scene.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <string>
#include <vector>

#include "tessera/render/geometry/intersection.h"
#include "tessera/render/geometry/mesh.h"

namespace tessera {

// How Embree lays out the BVH. Compact (RTC_SCENE_FLAG_COMPACT) stores triangles by index
// into the mesh's own arrays instead of copying their vertices: about half the BVH memory
// and no build-time copy, for slower tracing (docs/performance.md, "Worker memory"). Both
// stay robust (watertight).
enum class BvhLayout { Fast, Compact };

// What a closest-hit query returns before the surface record is computed.
struct RayHit {
    float t = 0, u = 0, v = 0;
    uint32_t geomID = RTC_INVALID_GEOMETRY_ID;
    uint32_t primID = 0;
    bool found() const { return geomID != RTC_INVALID_GEOMETRY_ID; }
};

class Accel {
public:
    explicit Accel(BvhLayout layout = BvhLayout::Fast);
    ~Accel();
    Accel(const Accel&) = delete;
    Accel& operator=(const Accel&) = delete;

    void addMesh(const Mesh* mesh);
    void build();

    // Closest hit within [ray.mint, ray.maxt]; fills `its` from the mesh data.
    bool intersect(const Ray3f& ray, Intersection& its) const;
    // Any hit within [ray.mint, ray.maxt].
    bool occluded(const Ray3f& ray) const;

    // Streams of rays, traced as packets of up to 16 (rtcIntersect16 / rtcOccluded16).
    // `coherent` tells Embree that neighbouring lanes travel alike (camera rays, or shadow
    // rays from nearby points to one light). Arrays are indexed by lane: entry lanes[k] for
    // k < n.
    void intersect(const Ray3f* rays, const uint32_t* lanes, uint32_t n, bool coherent,
                   RayHit* hits) const;
    // blocked[lane] = 1 when something lies within [ray.mint, ray.maxt], else 0.
    void occluded(const Ray3f* rays, const uint32_t* lanes, uint32_t n, bool coherent,
                  uint8_t* blocked) const;
    // The surface record of a hit found by the stream call (hit.geomID valid).
    void fill(const Ray3f& ray, const RayHit& hit, Intersection& its) const;
    // A hit's texture coordinates as fill() sets them (its barycentrics where the mesh has no
    // texture coordinates).
    static Point2f hitUV(const Mesh& mesh, const RayHit& hit);
    // The mesh of Embree geometry id `geomID` (a hit's), without filling its record.
    const Mesh* meshOf(uint32_t geomID) const { return meshes_[geomID]; }

    RTCScene handle() const { return scene_; }

private:
    RTCDevice device_ = nullptr;
    RTCScene scene_ = nullptr;
    std::vector<const Mesh*> meshes_;  // indexed by Embree geometry id
};

// Rays traced through Accel (all scenes, all threads) since the process started: for the
// benchmarks (bench/embree), which compare the integrators' ray rate with raw Embree. Each
// thread bumps its own cache-line-sized counter with plain loads and stores (no atomic
// read-modify-write, no branch after the first ray of a thread); rayCounts() sums them and
// may be off by the few rays in flight while it runs.
struct RayCounts {
    uint64_t intersect = 0;  // intersect() calls (closest hit)
    uint64_t occluded = 0;   // occluded() calls (any hit, shadow rays)
    // Of the rays above, those traced by the stream calls, in packets with and without the
    // coherent flag; the rest went one at a time.
    uint64_t intersectCoherent = 0, intersectIncoherent = 0;
    uint64_t occludedCoherent = 0, occludedIncoherent = 0;
    // Nanoseconds the tracing threads spent inside the stream calls (packets in, Embree,
    // results out), summed over threads: counted only while setStreamTiming(true).
    uint64_t streamNanos = 0;
};
RayCounts rayCounts();
// Whether the stream calls time themselves into RayCounts::streamNanos (off by default: two
// clock reads per call).
void setStreamTiming(bool on);

// Forces Embree's code path (its device configuration "isa=NAME"): sse2, sse4.2, avx, avx2
// or avx512; empty lets Embree pick the widest this CPU has. Hits are not bit-identical
// across code paths (nor across CPU makers, whose reciprocal estimates Embree refines), so
// this is for reproducing one machine's numbers on another, not for speed. Call it before
// the first scene is loaded; without it, TESSERA_EMBREE_ISA gives the choice.
void setEmbreeIsa(const std::string& isa);

// The process-wide Embree device (created on first use).
RTCDevice embreeDevice();
// The device for BVHs of `layout`: compact ones may use a narrower code path (accel.cpp).
RTCDevice embreeDevice(BvhLayout layout);

}  // namespace tessera
