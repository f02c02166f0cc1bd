#include "tessera/render/geometry/accel.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <deque>
#include <mutex>
#include <string>

#include "tessera/render/core/error.h"

namespace tessera {

namespace {
// A shading normal that puts the view direction wi on the other side than the triangle
// does (above the triangle but below the shading horizon, or the reverse) makes every BSDF
// return 0 there: black fringes on lit surfaces. Such a normal is bent towards the
// geometric normal (oriented like it) until wi is 1% of its geometric cosine on the
// triangle's side of the shading horizon; normals that agree with the triangle are kept,
// so the shading stays continuous across the edge of the fringe.
Normal3f viewConsistentNormal(const Normal3f& ns, const Normal3f& ng, const Vector3f& wi) {
    Normal3f g = dot(ng, ns) < 0 ? -ng : ng;
    float s = dot(ns, wi), c = dot(g, wi);
    if (c == 0 || s * c > 0) return ns;
    // (ns + t g) . wi = 0.01 c with t > 0; |ns + t g| >= 1 because ns . g >= 0.
    float t = (0.01f * c - s) / c;
    Normal3f b = normalize(ns + g * t);
    return b.isFinite() ? b : g;
}

void embreeError(void*, RTCError code, const char* str) {
    // Embree calls this from inside its API; a throw from here would cross C frames, so
    // remember the message and let the caller check rtcGetDeviceError.
    fmt::print(stderr, "embree error {}: {}\n", int(code), str ? str : "");
}
// One slot per thread that ever traced a ray; slots live until the process ends (threads are
// pool threads, few and long-lived), so the sum never loses a finished thread's rays.
struct alignas(64) RaySlot {
    std::atomic<uint64_t> intersect{0}, occluded{0};
    std::atomic<uint64_t> intersectCoherent{0}, intersectIncoherent{0};
    std::atomic<uint64_t> occludedCoherent{0}, occludedIncoherent{0};
    std::atomic<uint64_t> streamNanos{0};
};
std::atomic<bool> streamTiming{false};

// Times a stream call into its thread's slot while setStreamTiming(true).
class StreamTimer {
public:
    StreamTimer() : on_(streamTiming.load(std::memory_order_relaxed)) {
        if (on_) t0_ = std::chrono::steady_clock::now();
    }
    void stop(RaySlot& slot) const;

private:
    bool on_;
    std::chrono::steady_clock::time_point t0_;
};
std::mutex slotsMutex;
std::deque<RaySlot> slots;

RaySlot* newSlot() {
    std::lock_guard<std::mutex> lock(slotsMutex);
    return &slots.emplace_back();
}

// A constant-initialised thread_local: no TLS init guard on every ray.
thread_local RaySlot* tlsSlot = nullptr;
inline RaySlot& mySlot() {
    if (!tlsSlot) [[unlikely]]
        tlsSlot = newSlot();
    return *tlsSlot;
}

// Only the owning thread writes its slot: relaxed load + store is a plain increment.
inline void bump(std::atomic<uint64_t>& c, uint64_t by = 1) {
    c.store(c.load(std::memory_order_relaxed) + by, std::memory_order_relaxed);
}

void StreamTimer::stop(RaySlot& slot) const {
    if (!on_) return;
    const auto dt = std::chrono::steady_clock::now() - t0_;
    bump(slot.streamNanos,
         uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(dt).count()));
}
}  // namespace

void setStreamTiming(bool on) { streamTiming.store(on, std::memory_order_relaxed); }

RayCounts rayCounts() {
    std::lock_guard<std::mutex> lock(slotsMutex);
    RayCounts r;
    for (const RaySlot& s : slots) {
        r.intersect += s.intersect.load(std::memory_order_relaxed);
        r.occluded += s.occluded.load(std::memory_order_relaxed);
        r.intersectCoherent += s.intersectCoherent.load(std::memory_order_relaxed);
        r.intersectIncoherent += s.intersectIncoherent.load(std::memory_order_relaxed);
        r.occludedCoherent += s.occludedCoherent.load(std::memory_order_relaxed);
        r.occludedIncoherent += s.occludedIncoherent.load(std::memory_order_relaxed);
        r.streamNanos += s.streamNanos.load(std::memory_order_relaxed);
    }
    return r;
}

namespace {
std::mutex isaMutex;
std::string isaChoice;  // empty: Embree picks the widest code path this CPU has
bool deviceMade = false;

void checkIsaName(const std::string& isa) {
    static const char* const known[] = {"sse2", "sse4.2", "avx", "avx2", "avx512"};
    // Embree reads a name it does not know as sse2, without a word.
    if (!isa.empty() && std::find(std::begin(known), std::end(known), isa) == std::end(known))
        throwError("unknown Embree ISA \"{}\" (sse2, sse4.2, avx, avx2 or avx512)", isa);
}
}  // namespace

void setEmbreeIsa(const std::string& isa) {
    checkIsaName(isa);
    std::lock_guard<std::mutex> lock(isaMutex);
    if (deviceMade && isa != isaChoice)
        throwError("the Embree ISA must be chosen before the first scene is loaded");
    isaChoice = isa;
}

namespace {

RTCDevice makeDevice(const std::string& isa) {
    // "isa=NAME" forces that code path; Embree refuses one this CPU does not have.
    const std::string config = isa.empty() ? "" : "isa=" + isa;
    RTCDevice device = rtcNewDevice(config.empty() ? nullptr : config.c_str());
    if (!device) {
        RTCError e = rtcGetDeviceError(nullptr);
        if (e == RTC_ERROR_UNSUPPORTED_CPU)
            throwError("this CPU cannot run Embree's {} code (--embree-isa, TESSERA_EMBREE_ISA)",
                       isa);
        throwError("cannot create the Embree device (error {})", int(e));
    }
    rtcSetDeviceErrorFunction(device, embreeError, nullptr);
    return device;
}

// The ISA the devices use: the one chosen (setEmbreeIsa, TESSERA_EMBREE_ISA), else Embree's.
std::string chosenIsa() {
    std::lock_guard<std::mutex> lock(isaMutex);
    if (isaChoice.empty()) {
        const char* env = std::getenv("TESSERA_EMBREE_ISA");
        if (env) checkIsaName(isaChoice = env);
    }
    deviceMade = true;
    return isaChoice;
}

}  // namespace

RTCDevice embreeDevice() {
    static RTCDevice device = makeDevice(chosenIsa());
    return device;
}

RTCDevice embreeDevice(BvhLayout layout) {
    if (layout == BvhLayout::Fast) return embreeDevice();
    // Embree 3's AVX-512 traversal of compact BVHs can be slower than its AVX2 one by orders
    // of magnitude (docs/performance.md, "Worker memory"): without a chosen ISA, compact
    // scenes go through a device of their own capped at AVX2.
    static RTCDevice device = [] {
        const std::string isa = chosenIsa();
        if (!isa.empty()) return embreeDevice();
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx2")
                   ? makeDevice("avx2")
                   : embreeDevice();
    }();
    return device;
}

Accel::Accel(BvhLayout layout) : device_(embreeDevice(layout)) {
    scene_ = rtcNewScene(device_);
    // Robust traversal: no missed hits on shared edges and vertices (watertightness), nor
    // rays lost where two flat bounding boxes meet, at the edges of an axis-aligned room
    // (tests/stability, case 4).
    int flags = RTC_SCENE_FLAG_ROBUST;
    if (layout == BvhLayout::Compact) flags |= RTC_SCENE_FLAG_COMPACT;
    rtcSetSceneFlags(scene_, RTCSceneFlags(flags));
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
}

Accel::~Accel() {
    if (scene_) rtcReleaseScene(scene_);
}

void Accel::addMesh(const Mesh* mesh) {
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Shared buffers: Embree reads the mesh's own arrays, no copy.
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                               mesh->positionData(), 0, 3 * sizeof(float), mesh->vertexCount());
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, mesh->indexData(), 0,
                               3 * sizeof(uint32_t), mesh->triangleCount());
    rtcCommitGeometry(g);
    unsigned id = rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    if (id != meshes_.size()) throwError("unexpected Embree geometry id {}", id);
    meshes_.push_back(mesh);
}

void Accel::build() {
    rtcCommitScene(scene_);
    RTCError e = rtcGetDeviceError(device_);
    if (e != RTC_ERROR_NONE) throwError("Embree scene build failed (error {})", int(e));
}

bool Accel::intersect(const Ray3f& ray, Intersection& its) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = ray.o.x;
    rh.ray.org_y = ray.o.y;
    rh.ray.org_z = ray.o.z;
    rh.ray.dir_x = ray.d.x;
    rh.ray.dir_y = ray.d.y;
    rh.ray.dir_z = ray.d.z;
    rh.ray.tnear = ray.mint;
    rh.ray.tfar = ray.maxt;
    rh.ray.time = 0;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene_, &ctx, &rh);
    bump(mySlot().intersect);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    RayHit h;
    h.t = rh.ray.tfar;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    h.geomID = rh.hit.geomID;
    h.primID = rh.hit.primID;
    fill(ray, h, its);
    return true;
}

Point2f Accel::hitUV(const Mesh& mesh, const RayHit& hit) {
    const float b1 = hit.u, b2 = hit.v, b0 = 1 - b1 - b2;
    if (!mesh.hasUVs()) return Point2f(b1, b2);
    const uint32_t* t = mesh.triangle(hit.primID);
    Point2f u0 = mesh.uv(t[0]), u1 = mesh.uv(t[1]), u2 = mesh.uv(t[2]);
    return Point2f(u0.x * b0 + u1.x * b1 + u2.x * b2, u0.y * b0 + u1.y * b1 + u2.y * b2);
}

void Accel::fill(const Ray3f& ray, const RayHit& hit, Intersection& its) const {
    const Mesh* mesh = meshes_[hit.geomID];
    uint32_t f = hit.primID;
    const uint32_t* t = mesh->triangle(f);
    float b1 = hit.u, b2 = hit.v, b0 = 1 - b1 - b2;
    Point3f p0 = mesh->position(t[0]), p1 = mesh->position(t[1]), p2 = mesh->position(t[2]);

    its.t = hit.t;
    its.mesh = mesh;
    its.primIndex = f;
    // The barycentric position is more accurate than o + t d far from the origin.
    its.p = p0 * b0 + p1 * b1 + p2 * b2;
    Normal3f ng = normalize(cross(p1 - p0, p2 - p0));
    // Where the vertex coordinates cancel exactly (a triangle in the plane z = 0) the bound
    // is exactly zero, but Embree's own test of the spawned ray rounds at the scale of the
    // triangle: keep a floor of a few ULPs of its longest edge along the normal.
    float edge =
        std::sqrt(std::max({squaredNorm(p1 - p0), squaredNorm(p2 - p0), squaredNorm(p2 - p1)}));
    its.pError = barycentricError(p0, p1, p2, b0, b1, b2) + vabs(ng) * (floatGamma(3) * edge);
    its.wi = -ray.d;
    its.ng = ng;
    its.uv = hitUV(*mesh, hit);
    if (mesh->hasNormals()) {
        Normal3f n =
            normalize(mesh->normal(t[0]) * b0 + mesh->normal(t[1]) * b1 + mesh->normal(t[2]) * b2);
        bool valid = n.isFinite() && squaredNorm(n) > 0.5f;
        // A ray starting within the error bound of this triangle's plane that hits it is
        // one spawnRay sent into the surface to be blocked by it: that light stays blocked,
        // so the normal is not bent for it. Bending there would bounce it on along chains of
        // such hits that creep into corners, where float rounding lets them out of the box.
        // (That origin is offset by the previous hit's bound plus an ULP; 4 is the margin
        // for the two bounds differing.)
        float bound = 4 * (dot(vabs(ng), its.pError) + floatGamma(1) * norm(its.p));
        bool blockedRay = std::abs(dot(ng, ray.o - its.p)) <= bound;
        its.shFrame = !valid       ? Frame(ng)
                      : blockedRay ? Frame(n)
                                   : Frame(viewConsistentNormal(n, ng, its.wi));
    } else {
        its.shFrame = Frame(ng);
    }
}

bool Accel::occluded(const Ray3f& ray) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = ray.o.x;
    r.org_y = ray.o.y;
    r.org_z = ray.o.z;
    r.dir_x = ray.d.x;
    r.dir_y = ray.d.y;
    r.dir_z = ray.d.z;
    r.tnear = ray.mint;
    r.tfar = ray.maxt;
    r.time = 0;
    r.mask = 0xFFFFFFFFu;
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(scene_, &ctx, &r);
    bump(mySlot().occluded);
    // Embree sets tfar to -inf on a hit.
    return r.tfar < 0;
}

namespace {
constexpr uint32_t kPacket = 16;

// Fills packet lanes [0, m) from rays lanes[0..m) and marks the rest invalid. Where the
// CPU has no 16-wide kernels Embree traces a packet as a stream, which ignores the valid
// mask and takes a ray with tnear > tfar as inactive: the unused lanes get such a ray.
template <class Packet>
void loadPacket(Packet& r, int* valid, const Ray3f* rays, const uint32_t* lanes, uint32_t m) {
    for (uint32_t j = 0; j < kPacket; ++j) {
        if (j >= m) {
            valid[j] = 0;
            r.org_x[j] = r.org_y[j] = r.org_z[j] = 0;
            r.dir_x[j] = r.dir_y[j] = 0;
            r.dir_z[j] = 1;
            r.tnear[j] = 1;
            r.tfar[j] = 0;
            r.time[j] = 0;
            r.mask[j] = 0;
            r.id[j] = j;
            r.flags[j] = 0;
            continue;
        }
        const Ray3f& ray = rays[lanes[j]];
        valid[j] = -1;
        r.org_x[j] = ray.o.x;
        r.org_y[j] = ray.o.y;
        r.org_z[j] = ray.o.z;
        r.dir_x[j] = ray.d.x;
        r.dir_y[j] = ray.d.y;
        r.dir_z[j] = ray.d.z;
        r.tnear[j] = ray.mint;
        r.tfar[j] = ray.maxt;
        r.time[j] = 0;
        r.mask[j] = 0xFFFFFFFFu;
        r.id[j] = j;
        r.flags[j] = 0;
    }
}
}  // namespace

void Accel::intersect(const Ray3f* rays, const uint32_t* lanes, uint32_t n, bool coherent,
                      RayHit* hits) const {
    const StreamTimer timer;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags =
        coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[kPacket];
    for (uint32_t k = 0; k < n; k += kPacket) {
        uint32_t m = std::min(kPacket, n - k);
        loadPacket(rh.ray, valid, rays, lanes + k, m);
        for (uint32_t j = 0; j < kPacket; ++j) {
            rh.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, scene_, &ctx, &rh);
        for (uint32_t j = 0; j < m; ++j) {
            RayHit& h = hits[lanes[k + j]];
            h.geomID = rh.hit.geomID[j];
            h.primID = rh.hit.primID[j];
            h.t = rh.ray.tfar[j];
            h.u = rh.hit.u[j];
            h.v = rh.hit.v[j];
            // The hit record reads the triangle's indices next: on meshes larger than the
            // caches, ask for them now, while the other packets trace.
            if (h.found()) __builtin_prefetch(meshes_[h.geomID]->triangle(h.primID));
        }
    }
    RaySlot& slot = mySlot();
    bump(slot.intersect, n);
    bump(coherent ? slot.intersectCoherent : slot.intersectIncoherent, n);
    timer.stop(slot);
}

void Accel::occluded(const Ray3f* rays, const uint32_t* lanes, uint32_t n, bool coherent,
                     uint8_t* blocked) const {
    const StreamTimer timer;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags =
        coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    alignas(64) RTCRay16 r;
    alignas(64) int valid[kPacket];
    for (uint32_t k = 0; k < n; k += kPacket) {
        uint32_t m = std::min(kPacket, n - k);
        loadPacket(r, valid, rays, lanes + k, m);
        rtcOccluded16(valid, scene_, &ctx, &r);
        // Embree sets tfar to -inf on a hit.
        for (uint32_t j = 0; j < m; ++j) blocked[lanes[k + j]] = r.tfar[j] < 0 ? 1 : 0;
    }
    RaySlot& slot = mySlot();
    bump(slot.occluded, n);
    bump(coherent ? slot.occludedCoherent : slot.occludedIncoherent, n);
    timer.stop(slot);
}

}  // namespace tessera
