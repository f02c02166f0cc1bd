#include "tessera/render/render/wavefront.h"

#include <algorithm>
#include <array>
#include <functional>
#include <initializer_list>
#include <unordered_map>
#include <vector>

#include "tessera/render/camera/camera.h"
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/emitters/area_light_table.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/emitter_triangles.h"
#include "tessera/render/geometry/hit_lanes.h"
#include "tessera/render/geometry/spawn_lanes.h"
#include "tessera/render/guiding/mixture.h"
#include "tessera/render/integrators/path_dimensions.h"
#include "tessera/render/integrators/path_tracer.h"
#include "tessera/render/render/film_sample.h"
#include "tessera/render/render/splat.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace wavefront_detail {

// A list of lane (slot) indices with a fixed capacity: no allocation while rendering.
struct Lanes {
    std::vector<uint32_t> v;
    uint32_t n = 0;
    void reserve(uint32_t cap) { v.assign(cap, 0); }
    void clear() { n = 0; }
    void push(uint32_t i) { v[n++] = i; }
    const uint32_t* data() const { return v.data(); }
    uint32_t* begin() { return v.data(); }
    uint32_t* end() { return v.data() + n; }
};

// The arrays per quantity of the stages that run over SIMD lanes (AreaLightLanes, HitLanes,
// SpawnLanes, EmitterRayLanes). One stage runs at a time, so they share them: a stage's inputs come
// first, then its outputs.
struct LaneScratch {
    static constexpr size_t kArrays =
        std::max({size_t(AreaLightLanes::kIns) + size_t(AreaLightLanes::kOuts),
                  size_t(HitLanes::kIns) + size_t(HitLanes::kOuts),
                  size_t(SpawnLanes::kIns) + size_t(SpawnLanes::kOuts),
                  size_t(EmitterRayLanes::kIns) + size_t(EmitterRayLanes::kOuts),
                  size_t(CameraRayLanes::kIns) + size_t(CameraRayLanes::kOuts)});
    static constexpr uint32_t kPad = std::max({kAreaLightPad, kHitPad, kSpawnPad, kEmitterRayPad});
    std::array<std::vector<float>, kArrays> f;
    std::vector<int32_t> ok;  // AreaLightLanes' flags

    void reserve(uint32_t cap) {
        const uint32_t padded = (cap + kPad - 1) / kPad * kPad;
        for (auto& v : f) v.assign(padded, 0.0f);
        ok.assign(padded, 0);
    }
    size_t bytes() const {
        size_t b = ok.capacity() * sizeof(int32_t);
        for (const auto& v : f) b += v.capacity() * sizeof(float);
        return b;
    }
};

// One stage's view of the scratch arrays (L: its lanes type): what its kernel reads, filled
// from the path slots, and what it writes.
template <class L>
struct LaneArrays {
    float* in[L::kIns];
    float* out[L::kOuts];
    int32_t* ok;

    explicit LaneArrays(LaneScratch& s) : ok(s.ok.data()) {
        for (int k = 0; k < L::kIns; ++k) in[k] = s.f[size_t(k)].data();
        for (int k = 0; k < L::kOuts; ++k) out[k] = s.f[size_t(L::kIns) + size_t(k)].data();
    }
    void set(typename L::In f, uint32_t k, const Vector3f& v) {
        in[f][k] = v.x, in[f + 1][k] = v.y, in[f + 2][k] = v.z;
    }
    // Lane k's hit record, for the stages that read one (AreaLightLanes, SpawnLanes: p,
    // pError, ng, wi and the shading frame, named alike).
    void setRecord(uint32_t k, const Intersection& its) {
        set(L::kPX, k, its.p), set(L::kErrX, k, its.pError), set(L::kNgX, k, its.ng);
        set(L::kBackX, k, its.wi), set(L::kSX, k, its.shFrame.s);
        set(L::kTX, k, its.shFrame.t), set(L::kNX, k, its.shFrame.n);
    }
    Vector3f get(typename L::Out f, uint32_t k) const {
        return {out[f][k], out[f + 1][k], out[f + 2][k]};
    }
    L lanes(uint32_t n) const {
        L l;
        l.n = n;
        for (int k = 0; k < L::kIns; ++k) l.in[k] = in[k];
        for (int k = 0; k < L::kOuts; ++k) l.out[k] = out[k];
        if constexpr (requires { l.ok; }) l.ok = ok;
        return l;
    }
};

// The hit record's quantities come first, in one order, in the inputs of the stages that read
// it in place (PathBatch::Impl::rec).
static_assert(AreaLightLanes::kPX == 0 && SpawnLanes::kPX == 0 && AreaLightLanes::kErrX == 3 &&
              SpawnLanes::kErrX == 3 && AreaLightLanes::kNgX == 6 && SpawnLanes::kNgX == 6 &&
              AreaLightLanes::kBackX == 9 && SpawnLanes::kBackX == 9 && AreaLightLanes::kSX == 12 &&
              SpawnLanes::kSX == 12 && AreaLightLanes::kTX == 15 && SpawnLanes::kTX == 15 &&
              AreaLightLanes::kNX == 18 && SpawnLanes::kNX == 18 &&
              AreaLightLanes::kUSelect == 21 && SpawnLanes::kWoX == 21);

}  // namespace wavefront_detail

using wavefront_detail::LaneArrays;
using wavefront_detail::Lanes;
using wavefront_detail::LaneScratch;

// Per-slot path state, one array per quantity (indexed by slot), and the lane lists of
// the stages.
struct PathBatch::Impl {
    uint32_t cap;
    // Identity and film position of each slot's camera sample.
    std::vector<SampleId> id;
    std::vector<uint64_t> item;  // the caller's number of the sample (tracePaths)
    std::vector<Point2f> film;
    std::vector<float> filmWeight, filmNorm;  // with filter importance (film_sample.h)
    // The path.
    std::vector<PathState> st;
    std::vector<Ray3f> ray;
    std::vector<RayHit> hit;
    std::vector<uint8_t> mayHit;  // a last segment's EmitterTriangles::mayHit
    // The hit record. Where the stages read the hit kernel's records in place (recordLanes and
    // PathStages::recordsSuffice), it is written only for lanes that hit an emitter.
    std::vector<Intersection> its;
    std::vector<Point2f> uv;     // the hit's texture coordinates (its.uv)
    std::vector<Vector3f> wi;    // local direction back along the ray
    std::vector<uint32_t> bsdf;  // index into the call's BSDF table
    // Sample numbers: the camera's four dimensions, then each bounce's pathdim::kPerBounce,
    // starting at dimension firstDim.
    std::vector<uint32_t> firstDim;
    std::vector<float> u;
    // Light sampling.
    std::vector<LightQuery> light;
    std::vector<BSDFQueryRecord> lightRec;
    std::vector<Color3f> lightF, contribution;
    std::vector<float> lightPdf;
    std::vector<Ray3f> shadow;
    std::vector<uint8_t> blocked;
    LaneScratch lanes;  // the stages that run over SIMD lanes
    // The hit records of this round's B.fills as arrays per quantity (AreaLightLanes' and
    // SpawnLanes' first inputs), in that order: lane fillPos[slot]. The hit kernel writes them
    // and the light and spawn kernels read them in place, where recordLanes (the hit kernel
    // ran this round).
    static constexpr uint32_t kRecordArrays = 21;
    std::array<std::vector<float>, kRecordArrays> rec;
    std::vector<uint32_t> fillPos;
    bool recordLanes = false;
    // BSDF sampling.
    std::vector<BSDFQueryRecord> bsdfRec;
    std::vector<Color3f> bsdfWeight;
    std::vector<float> bsdfPdf;
    std::vector<Point2f> uBsdf;
    // The guide's mixture at each slot's vertex (guiding/mixture.h): allocated by the first
    // guided render (reserveGuided), so that the other integrators' path state is as before.
    std::vector<uint32_t> mixLeaf;
    std::vector<float> mixAlpha;
    // Stage lists.
    Lanes freeSlots, camera, active, lasts, traced, probes, dark, hits, fills, next, lights, evals,
        samples, guided, shadowsFirst, shadowsLater, ended, grouped;
    std::vector<uint32_t> groupCount;

    explicit Impl(uint32_t c) : cap(c) {
        id.resize(c);
        item.resize(c);
        film.resize(c);
        filmWeight.resize(c);
        filmNorm.resize(c);
        st.resize(c);
        ray.resize(c);
        hit.resize(c);
        mayHit.resize(c);
        its.resize(c);
        uv.resize(c);
        wi.resize(c);
        bsdf.resize(c);
        firstDim.resize(c);
        u.resize(size_t(c) * pathdim::kPerBounce);
        light.resize(c);
        lightRec.resize(c);
        lightF.resize(c);
        contribution.resize(c);
        lightPdf.resize(c);
        shadow.resize(c);
        blocked.resize(c);
        bsdfRec.resize(c);
        bsdfWeight.resize(c);
        bsdfPdf.resize(c);
        uBsdf.resize(c);
        lanes.reserve(c);
        for (auto& r : rec)
            r.assign((c + LaneScratch::kPad - 1) / LaneScratch::kPad * LaneScratch::kPad, 0.0f);
        fillPos.resize(c);
        for (Lanes* l :
             {&freeSlots, &camera, &active, &lasts, &traced, &probes, &dark, &hits, &fills, &next,
              &lights, &evals, &samples, &shadowsFirst, &shadowsLater, &ended, &grouped})
            l->reserve(c);
    }
    void reserveGuided() {
        if (mixLeaf.size() == cap) return;
        mixLeaf.resize(cap);
        mixAlpha.resize(cap);
        guided.reserve(cap);
    }

    // Bytes held, from the arrays themselves, so that a new array is counted too.
    size_t bytes() const {
        size_t b = 0;
        auto add = [&b](const auto& v) { b += v.capacity() * sizeof(v[0]); };
        add(id), add(item), add(film), add(filmWeight), add(filmNorm), add(st), add(ray), add(hit),
            add(mayHit), add(its), add(uv), add(wi), add(bsdf);
        add(firstDim), add(u), add(light), add(lightRec), add(lightF), add(contribution);
        add(lightPdf), add(shadow), add(blocked), add(bsdfRec), add(bsdfWeight), add(bsdfPdf);
        add(uBsdf), add(mixLeaf), add(mixAlpha);
        b += lanes.bytes();
        for (const auto& r : rec) add(r);
        add(fillPos);
        for (const Lanes* l :
             {&freeSlots, &camera, &active, &lasts, &traced, &probes, &dark, &hits, &fills, &next,
              &lights, &evals, &samples, &guided, &shadowsFirst, &shadowsLater, &ended, &grouped})
            add(l->v);
        return b;
    }
};

PathBatch::PathBatch(uint32_t capacity) : impl_(std::make_unique<Impl>(std::max(capacity, 16u))) {}
PathBatch::~PathBatch() = default;
uint32_t PathBatch::capacity() const { return impl_->cap; }
size_t PathBatch::memoryBytes() const { return impl_->bytes(); }

namespace {

// The BSDFs of a scene, numbered, and each mesh's (by Embree geometry id = mesh index).
struct BsdfTable {
    std::vector<const BSDF*> bsdfs;
    std::vector<uint8_t> smooth;
    std::vector<uint32_t> ofMesh;

    explicit BsdfTable(const Scene& scene) {
        std::unordered_map<const BSDF*, uint32_t> index;
        for (const auto& m : scene.meshes()) {
            auto [it, fresh] = index.emplace(m->bsdf(), uint32_t(bsdfs.size()));
            if (fresh) {
                bsdfs.push_back(m->bsdf());
                smooth.push_back(m->bsdf()->hasSmoothComponent() ? 1 : 0);
            }
            ofMesh.push_back(it->second);
        }
    }
};

// Sorts `in` by key(lane) into `out` (counting sort over keys < keys), calling
// fn(first, count, key) for every non-empty group.
template <class Key, class Fn>
void forEachGroup(const Lanes& in, Lanes& out, std::vector<uint32_t>& count, uint32_t keys, Key key,
                  Fn fn) {
    count.assign(keys + 1, 0);
    for (uint32_t k = 0; k < in.n; ++k) ++count[key(in.v[k]) + 1];
    for (uint32_t g = 0; g < keys; ++g) count[g + 1] += count[g];
    // count[g] is now the start of group g; advance it while placing.
    std::vector<uint32_t>& start = count;
    for (uint32_t k = 0; k < in.n; ++k) {
        uint32_t l = in.v[k];
        out.v[start[key(l)]++] = l;
    }
    out.n = in.n;
    // start[g] now holds the end of group g.
    uint32_t begin = 0;
    for (uint32_t g = 0; g < keys; ++g) {
        uint32_t end = start[g];
        if (end > begin) fn(out.data() + begin, end - begin, g);
        begin = end;
    }
}

}  // namespace

namespace {

// One round's stages over the batch's lanes, each over every lane it concerns. kGuided: the
// paths sample a guide's mixture (path_guided); without it, nothing of the guide is run.
template <bool kGuided>
struct PathStages {
    const Scene& scene;
    const Sampler& sampler;
    PathBatch::Impl& B;
    const Camera& cam;
    const Accel& accel;
    const PathStrategy& S;
    const int maxDepth, rrDepth;
    // Stages the scene cannot use are not run.
    const bool lights, environment;
    const BsdfTable table;
    const uint32_t nBsdfs;
    const AreaLightTable* areaLights;  // the lights as flat arrays, where they qualify
    // The emitters' triangles, where a path's last segment can skip its closest-hit query.
    const EmitterTriangles* emitterTriangles;
    const GuideSampling guiding;  // path_guided's guide on this thread, else none
    // Whether the stages after the hit kernel need nothing of a lane's Intersection but what
    // its records in place hold (and B.uv), unless the lane hit an emitter: the light samples
    // come from the area light kernel (or there are none) and no guide reads the vertex.
    const bool recordsSuffice;

    PathStages(const Scene& sc, const PathTracer& integrator, const Sampler& smp,
               PathBatch::Impl& b)
        : scene(sc),
          sampler(smp),
          B(b),
          cam(*sc.camera()),
          accel(sc.accel()),
          S(integrator.strategy()),
          maxDepth(integrator.maxDepth()),
          rrDepth(integrator.rrDepth()),
          lights(S.sampleLights && !sc.emitters().empty()),
          environment(!sc.infiniteEmitters().empty()),
          table(sc),
          nBsdfs(uint32_t(table.bsdfs.size())),
          areaLights(sc.areaLights()),
          emitterTriangles(maxDepth > 0 ? sc.emitterTriangles() : nullptr),
          guiding(integrator.guideSampling()),
          recordsSuffice(!kGuided && (areaLights != nullptr || !lights)) {
        if constexpr (kGuided) B.reserveGuided();
    }

    // This bounce's sample numbers, kDims per lane.
    static constexpr uint32_t kDims = pathdim::kPerBounce;
    float u1(uint32_t i, uint32_t d) const { return B.u[size_t(i) * kDims + d]; }
    Point2f u2(uint32_t i, uint32_t d) const { return Point2f(u1(i, d), u1(i, d + 1)); }

    // The new camera samples' rays, then every ray of the round traced. place(slot, u)
    // sets the slot's film position and weight from its film dimensions u[0], u[1].
    template <class Place>
    void trace(Place&& place) {
        if (B.camera.n > 0) {
            // Film position and aperture: dimensions 0-3 (pathdim::kFilm, kLens).
            constexpr uint32_t kCam = pathdim::kFirstBounce;
            for (uint32_t k = 0; k < B.camera.n; ++k) B.firstDim[B.camera.v[k]] = 0;
            sampler.prepare(B.id.data(), B.camera.data(), B.camera.n);
            sampler.values(B.id.data(), B.firstDim.data(), B.camera.data(), B.camera.n, kCam,
                           B.u.data());
            for (uint32_t k = 0; k < B.camera.n; ++k) {
                uint32_t i = B.camera.v[k];
                place(i, &B.u[size_t(i) * kCam] + pathdim::kFilm);
                B.st[i] = PathState();
            }
            if (!cameraRaysOfLanes()) {
                for (uint32_t k = 0; k < B.camera.n; ++k) {
                    uint32_t i = B.camera.v[k];
                    const float* u = &B.u[size_t(i) * kCam];
                    B.st[i].beta = cam.sampleRay(B.ray[i], B.film[i],
                                                 Point2f(u[pathdim::kLens], u[pathdim::kLens + 1]));
                }
            }
            accel.intersect(B.ray.data(), B.camera.data(), B.camera.n, true, B.hit.data());
        }
        B.dark.clear();
        if (B.active.n > 0) {
            const Lanes& traced = emitterTriangles ? traceLastSegments() : B.active;
            accel.intersect(B.ray.data(), traced.data(), traced.n, false, B.hit.data());
        }

        // All rays traced this round, camera rays first (their shadow rays stay together),
        // but for the last segments that reach no emitter.
        B.hits.clear();
        for (uint32_t k = 0; k < B.camera.n; ++k) B.hits.push(B.camera.v[k]);
        for (uint32_t k = 0; k < B.active.n; ++k)
            if (B.hit[B.active.v[k]].geomID != kDark) B.hits.push(B.active.v[k]);
    }

    // The new camera samples' rays over SIMD lanes (Camera::sampleRays; their weight, 1, is
    // PathState's own); false, having made none, where the camera or the CPU has no kernel.
    bool cameraRaysOfLanes() {
        using C = CameraRayLanes;
        LaneArrays<CameraRayLanes> a(B.lanes);
        const uint32_t n = B.camera.n;
        for (uint32_t k = 0; k < n; ++k) {
            const Point2f& f = B.film[B.camera.v[k]];
            a.in[C::kFilmX][k] = f.x, a.in[C::kFilmY][k] = f.y;
        }
        if (!cam.sampleRays(a.lanes(n))) return false;
        for (uint32_t k = 0; k < n; ++k)
            B.ray[B.camera.v[k]] =
                Ray3f(a.get(C::kOX, k), a.get(C::kDX, k), a.out[C::kMint][k], a.out[C::kMaxt][k]);
        return true;
    }

    // A RayHit's geomID for a last segment that ends in the dark: it meets no emitter, and
    // with a light at infinity something blocks it. Embree gives no geometry that id.
    static constexpr uint32_t kDark = RTC_INVALID_GEOMETRY_ID - 1;

    // The paths' last segments count only where they reach an emitter: one that cannot meet
    // an emitter's triangle (EmitterTriangles::mayHit) takes no closest-hit query. It ends in
    // the dark (B.dark), or with a light at infinity, where an any-hit query finds it
    // unblocked, leaves the scene (a hit not found). The active lanes that still need their
    // closest hit are returned.
    const Lanes& traceLastSegments() {
        B.lasts.clear();
        for (uint32_t k = 0; k < B.active.n; ++k)
            if (B.st[B.active.v[k]].depth >= maxDepth) B.lasts.push(B.active.v[k]);
        if (!mayHitOfLanes())
            for (uint32_t k = 0; k < B.lasts.n; ++k)
                B.mayHit[B.lasts.v[k]] = emitterTriangles->mayHit(B.ray[B.lasts.v[k]]);
        B.traced.clear();
        B.probes.clear();
        for (uint32_t k = 0; k < B.active.n; ++k) {
            const uint32_t i = B.active.v[k];
            if (B.st[i].depth < maxDepth || B.mayHit[i]) {
                B.traced.push(i);
            } else if (environment) {
                B.probes.push(i);
            } else {
                B.hit[i].geomID = kDark;
                B.dark.push(i);
            }
        }
        if (B.probes.n > 0) {
            accel.occluded(B.ray.data(), B.probes.data(), B.probes.n, false, B.blocked.data());
            for (uint32_t k = 0; k < B.probes.n; ++k) {
                const uint32_t i = B.probes.v[k];
                B.hit[i] = RayHit();
                if (B.blocked[i]) {
                    B.hit[i].geomID = kDark;
                    B.dark.push(i);
                }
            }
        }
        return B.traced;
    }

    // EmitterTriangles::mayHit of every lane of B.lasts at once (into B.mayHit), the same
    // answers; false, having answered nothing, where the CPU has no SIMD target.
    bool mayHitOfLanes() {
        using E = EmitterRayLanes;
        LaneArrays<EmitterRayLanes> a(B.lanes);
        const uint32_t n = B.lasts.n;
        for (uint32_t k = 0; k < n; ++k) {
            const Ray3f& r = B.ray[B.lasts.v[k]];
            a.set(E::kOX, k, r.o), a.set(E::kDX, k, r.d);
            a.in[E::kMint][k] = r.mint, a.in[E::kMaxt][k] = r.maxt;
        }
        if (!mayHitLanes(*emitterTriangles, a.lanes(n))) return false;
        for (uint32_t k = 0; k < n; ++k) B.mayHit[B.lasts.v[k]] = a.out[E::kMayHit][k] != 0;
        return true;
    }

    // Hit records, emission, the depth limit; the lanes that go on are sorted into the
    // stages' lists and get this bounce's sample numbers. finish(lane) ends a path.
    template <class Finish>
    void shade(Finish&& finish) {
        B.lights.clear();
        B.samples.clear();
        B.ended.clear();
        B.next.clear();
        B.evals.clear();  // first: every lane that goes on past this vertex
        for (uint32_t k = 0; k < B.dark.n; ++k) finish(B.dark.v[k]);
        fillRecords();
        for (uint32_t k = 0; k < B.hits.n; ++k) {
            uint32_t i = B.hits.v[k];
            PathState& st = B.st[i];
            if (!B.hit[i].found()) {
                if (environment) st.L += st.beta * escapedRadiance(scene, S, st, B.ray[i]);
                finish(i);
                continue;
            }
            const bool last = maxDepth > 0 && st.depth >= maxDepth;
            const bool emitter = accel.meshOf(B.hit[i].geomID)->emitter() != nullptr;
            // A path that ends here needs the hit record only for emission.
            if (last && !emitter) {
                finish(i);
                continue;
            }
            if (emitter) st.L += st.beta * hitRadiance(scene, S, st, B.its[i], B.ray[i]);
            if (last) {
                finish(i);
                continue;
            }
            B.bsdf[i] = table.ofMesh[B.hit[i].geomID];
            B.wi[i] = frameOf(i).toLocal(-B.ray[i].d);
            B.firstDim[i] = pathdim::bounce(uint32_t(st.depth - 1));
            B.evals.push(i);
            if constexpr (kGuided) setMixture(i);
            if (lights && table.smooth[B.bsdf[i]]) B.lights.push(i);
            if (S.sampleBSDF)
                B.samples.push(i);
            else
                B.ended.push(i);
        }

        // This bounce's sample numbers: one sampler call for every lane and dimension.
        if (B.evals.n > 0)
            sampler.values(B.id.data(), B.firstDim.data(), B.evals.data(), B.evals.n, kDims,
                           B.u.data());
    }

    // The guide's mixture at lane i's vertex (guiding.guide set).
    void setMixture(uint32_t i) {
        const Mixture m = mixtureAt(guiding, B.its[i], *table.bsdfs[B.bsdf[i]]);
        B.mixLeaf[i] = m.leaf;
        B.mixAlpha[i] = m.alpha;
    }
    Mixture mixture(uint32_t i) const {
        const uint32_t leaf = B.mixLeaf[i];
        return {*table.bsdfs[B.bsdf[i]],        *guiding.guide, B.its[i], leaf,
                guiding.guide->hasEnergy(leaf), B.mixAlpha[i]};
    }
    bool guidedAt(uint32_t i) const { return kGuided && B.mixAlpha[i] < 1; }
    // The density light sample i weighs against: the BSDF's (from its evaluation), or at a
    // guided vertex the mixture's.
    float lightMisPdf(uint32_t i) const {
        if constexpr (!kGuided) return B.lightPdf[i];
        if (!guidedAt(i) || B.lightF[i].isZero()) return B.lightPdf[i];
        float pb = 0, pg = -1;
        return mixture(i).pdf(B.lightRec[i], pb, pg);
    }

    // The hit records of every lane that needs one (a hit that is not the end of its path,
    // or an emitter's), over SIMD lanes where the CPU has a target, else by Accel::fill.
    void fillRecords() {
        B.fills.clear();
        for (uint32_t k = 0; k < B.hits.n; ++k) {
            const uint32_t i = B.hits.v[k];
            if (!B.hit[i].found()) continue;
            if (maxDepth > 0 && B.st[i].depth >= maxDepth &&
                !accel.meshOf(B.hit[i].geomID)->emitter())
                continue;
            B.fills.push(i);
        }
        if (fillRecordsOfLanes()) return;
        for (uint32_t k = 0; k < B.fills.n; ++k) {
            const uint32_t i = B.fills.v[k];
            accel.fill(B.ray[i], B.hit[i], B.its[i]);
            B.uv[i] = B.its[i].uv;
        }
    }

    // The vertices of every hit of B.fills asked for at once, before the gather reads them
    // lane after lane: on a mesh larger than the caches their misses then overlap.
    void prefetchVertices() const {
        for (uint32_t k = 0; k < B.fills.n; ++k) {
            const RayHit& h = B.hit[B.fills.v[k]];
            const Mesh& mesh = *accel.meshOf(h.geomID);
            const uint32_t* t = mesh.triangle(h.primID);
            for (int c = 0; c < 3; ++c) __builtin_prefetch(mesh.positionData() + 3 * size_t(t[c]));
        }
    }

    // Accel::fill for every lane of B.fills at once (geometry/hit_lanes.h), the same numbers
    // bit for bit; false, having filled nothing, where the CPU has no SIMD target.
    bool fillRecordsOfLanes() {
        using H = HitLanes;
        LaneArrays<HitLanes> a(B.lanes);
        const uint32_t n = B.fills.n;
        prefetchVertices();
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t i = B.fills.v[k];
            const RayHit& h = B.hit[i];
            const Mesh& mesh = *accel.meshOf(h.geomID);
            const uint32_t* t = mesh.triangle(h.primID);
            a.set(H::kP0X, k, mesh.position(t[0])), a.set(H::kP1X, k, mesh.position(t[1]));
            a.set(H::kP2X, k, mesh.position(t[2]));
            const bool normals = mesh.hasNormals();
            if (normals) {
                a.set(H::kN0X, k, mesh.normal(t[0])), a.set(H::kN1X, k, mesh.normal(t[1]));
                a.set(H::kN2X, k, mesh.normal(t[2]));
            }
            a.in[H::kHasNormals][k] = normals ? 1.0f : 0.0f;
            a.set(H::kOX, k, B.ray[i].o), a.set(H::kDX, k, B.ray[i].d);
            a.in[H::kU][k] = h.u, a.in[H::kV][k] = h.v;
        }
        // The kernel writes the records where the light and spawn kernels read them.
        using L = AreaLightLanes;
        HitLanes l = a.lanes(n);
        const std::pair<int, int> outputs[] = {{H::kPX, L::kPX},   {H::kErrX, L::kErrX},
                                               {H::kNgX, L::kNgX}, {H::kSX, L::kSX},
                                               {H::kTX, L::kTX},   {H::kNX, L::kNX}};
        for (auto [from, to] : outputs)
            for (int c = 0; c < 3; ++c) l.out[from + c] = B.rec[size_t(to) + size_t(c)].data();
        B.recordLanes = false;
        if (!fillHits(l)) return false;
        for (int c = 0; c < 3; ++c)
            for (uint32_t k = 0; k < n; ++k)
                B.rec[size_t(L::kBackX) + size_t(c)][k] = -a.in[H::kDX + c][k];
        B.recordLanes = true;
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t i = B.fills.v[k];
            const RayHit& h = B.hit[i];
            const Mesh& mesh = *accel.meshOf(h.geomID);
            B.fillPos[i] = k;
            B.uv[i] = Accel::hitUV(mesh, h);
            if (!recordsSuffice || mesh.emitter()) recordToIts(i);
        }
        return true;
    }
    Vector3f record(int q, uint32_t k) const {
        return {B.rec[size_t(q)][k], B.rec[size_t(q) + 1][k], B.rec[size_t(q) + 2][k]};
    }
    // Lane i's Intersection from its records in place (recordLanes).
    void recordToIts(uint32_t i) {
        using L = AreaLightLanes;
        const RayHit& h = B.hit[i];
        const uint32_t k = B.fillPos[i];
        Intersection& its = B.its[i];
        its.t = h.t;
        its.mesh = accel.meshOf(h.geomID);
        its.primIndex = h.primID;
        its.p = record(L::kPX, k);
        its.pError = record(L::kErrX, k);
        its.wi = record(L::kBackX, k);
        its.ng = record(L::kNgX, k);
        its.uv = B.uv[i];
        its.shFrame.s = record(L::kSX, k);
        its.shFrame.t = record(L::kTX, k);
        its.shFrame.n = record(L::kNX, k);
    }
    // Lane i's Intersection, whether or not the stages needed it so far.
    const Intersection& itsOf(uint32_t i) {
        if (B.recordLanes && recordsSuffice) recordToIts(i);
        return B.its[i];
    }
    // Lane i's hit point and shading frame, from its records where they are in place.
    Point3f pointOf(uint32_t i) const {
        return B.recordLanes ? record(AreaLightLanes::kPX, B.fillPos[i]) : B.its[i].p;
    }
    Frame frameOf(uint32_t i) const {
        if (!B.recordLanes) return B.its[i].shFrame;
        using L = AreaLightLanes;
        const uint32_t k = B.fillPos[i];
        Frame f;
        f.s = record(L::kSX, k), f.t = record(L::kTX, k), f.n = record(L::kNX, k);
        return f;
    }
    // Where a stage over SIMD lanes reads the record of lane i: in place at its fill position
    // (all `fills` lanes run, the others' results unread), else at k from a copy into `a`.
    template <class Arrays>
    uint32_t recordLaneOf(Arrays& a, uint32_t i, uint32_t k) {
        if (B.recordLanes) return B.fillPos[i];
        a.setRecord(k, itsOf(i));
        return k;
    }
    // The lanes a stage over n lanes runs, reading its records in place where it can; `rest`
    // (its other inputs) are zeroed for the lanes it runs for nothing.
    template <class Arrays>
    uint32_t runOverRecords(Arrays& a, uint32_t n, std::initializer_list<int> rest) {
        if (!B.recordLanes) return n;
        for (uint32_t q = 0; q < PathBatch::Impl::kRecordArrays; ++q) a.in[q] = B.rec[q].data();
        for (int q : rest) std::fill_n(a.in[q], B.fills.n, 0.0f);
        return B.fills.n;
    }

    // Light sampling: an emitter sample per lane, then the BSDF evaluation per BSDF; the
    // lanes with a contribution get a shadow ray.
    void sampleLights() {
        B.evals.clear();
        // Whether this round's shadow rays came with its light samples.
        bool batched = false;
        if (B.lights.n > 0) {
            batched = areaLights && sampleAreaLightsOfLanes();
            if (!batched) {
                for (uint32_t k = 0; k < B.lights.n; ++k) {
                    uint32_t i = B.lights.v[k];
                    if (sampleLight(scene, itsOf(i), B.wi[i], u1(i, pathdim::kLightSelect),
                                    u2(i, pathdim::kLightPoint), B.light[i], B.lightRec[i]))
                        B.evals.push(i);
                }
            }
            forEachGroup(
                B.evals, B.grouped, B.groupCount, nBsdfs, [&](uint32_t i) { return B.bsdf[i]; },
                [&](const uint32_t* g, uint32_t n, uint32_t b) {
                    BSDFBatch q;
                    q.lanes = g;
                    q.n = n;
                    q.rec = B.lightRec.data();
                    q.value = B.lightF.data();
                    q.pdf = B.lightPdf.data();
                    table.bsdfs[b]->evalBatch(q);
                });
        }
        B.shadowsFirst.clear();
        B.shadowsLater.clear();
        for (uint32_t k = 0; k < B.evals.n; ++k) {
            uint32_t i = B.evals.v[k];
            const float pdf = S.mis ? lightMisPdf(i) : 0.0f;
            if (batched ? lightWeight(B.light[i], B.lightRec[i], B.lightF[i], pdf, S.mis,
                                      B.st[i].beta, B.contribution[i])
                        : finishLight(B.light[i], itsOf(i), B.lightRec[i], B.lightF[i], pdf, S.mis,
                                      B.st[i].beta, B.contribution[i], B.shadow[i]))
                (B.st[i].depth == 1 ? B.shadowsFirst : B.shadowsLater).push(i);
        }
    }

    // sampleLight for every lane of B.lights at once over SIMD lanes (area_light_table.h),
    // and each sample's shadow ray (into B.shadow): the same numbers bit for bit, of which the
    // query keeps what lightWeight reads. The lanes
    // with a sample go to B.evals. False, having sampled nothing, where the CPU has no SIMD
    // target.
    bool sampleAreaLightsOfLanes() {
        using L = AreaLightLanes;
        LaneArrays<AreaLightLanes> a(B.lanes);
        const uint32_t n = B.lights.n;
        const uint32_t m = runOverRecords(a, n, {L::kUSelect, L::kU0, L::kU1});
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t i = B.lights.v[k];
            const uint32_t j = recordLaneOf(a, i, k);
            a.in[L::kUSelect][j] = u1(i, pathdim::kLightSelect);
            a.in[L::kU0][j] = u1(i, pathdim::kLightPoint);
            a.in[L::kU1][j] = u1(i, pathdim::kLightPoint + 1);
        }
        if (!sampleAreaLights(*areaLights, a.lanes(m))) return false;
        const float pSel = scene.emitterSelectionPdf();
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t i = B.lights.v[k];
            const uint32_t j = B.recordLanes ? B.fillPos[i] : k;
            if (!a.ok[j]) continue;
            // What lightWeight reads of the query; the shadow ray below stands for the rest.
            LightQuery& q = B.light[i];
            q.rec.pdf = a.out[L::kPdf][j];
            q.Le = Color3f(a.out[L::kLeR][j], a.out[L::kLeG][j], a.out[L::kLeB][j]);
            q.pSel = pSel;
            q.delta = false;
            B.lightRec[i] = BSDFQueryRecord(B.wi[i], a.get(L::kWoX, j), Measure::SolidAngle);
            B.lightRec[i].uv = B.uv[i];
            B.shadow[i] =
                Ray3f(a.get(L::kOriginX, j), a.get(L::kDirX, j), 0.0f, a.out[L::kMaxt][j]);
            B.evals.push(i);
        }
        return true;
    }

    // Roulette, then BSDF sampling per BSDF, then the next rays.
    void sampleBsdfs() {
        if (B.samples.n == 0) return;
        uint32_t kept = 0;
        for (uint32_t k = 0; k < B.samples.n; ++k) {
            uint32_t i = B.samples.v[k];
            PathState& st = B.st[i];
            if (!russianRoulette(u1(i, pathdim::kRoulette), st.depth - 1, rrDepth, st.beta,
                                 st.eta)) {
                B.ended.push(i);
                continue;
            }
            B.bsdfRec[i] = BSDFQueryRecord(B.wi[i]);
            B.bsdfRec[i].uv = B.uv[i];
            B.uBsdf[i] = u2(i, pathdim::kBsdf);
            B.samples.v[kept++] = i;
        }
        B.samples.n = kept;
        // Guided vertices sample their mixture one at a time; the rest by BSDF groups.
        B.guided.clear();
        if constexpr (kGuided) {
            kept = 0;
            for (uint32_t k = 0; k < B.samples.n; ++k) {
                const uint32_t i = B.samples.v[k];
                (guidedAt(i) ? B.guided.v[B.guided.n++] : B.samples.v[kept++]) = i;
            }
            B.samples.n = kept;
        }
        forEachGroup(
            B.samples, B.grouped, B.groupCount, nBsdfs, [&](uint32_t i) { return B.bsdf[i]; },
            [&](const uint32_t* g, uint32_t n, uint32_t b) {
                BSDFBatch q;
                q.lanes = g;
                q.n = n;
                q.rec = B.bsdfRec.data();
                q.u = B.uBsdf.data();
                q.value = B.bsdfWeight.data();
                q.pdf = B.bsdfPdf.data();
                table.bsdfs[b]->sampleBatch(q);
            });
        for (uint32_t k = 0; k < B.guided.n; ++k) {
            const uint32_t i = B.guided.v[k];
            float pdf = 0, pb = 0, pg = -1;
            B.bsdfWeight[i] = mixture(i).sample(B.bsdfRec[i], B.uBsdf[i], pdf, pb, pg);
            B.bsdfPdf[i] = pdf;
            B.samples.push(i);
        }
        const uint32_t before = B.next.n;
        for (uint32_t k = 0; k < B.samples.n; ++k) {
            uint32_t i = B.samples.v[k];
            if (advancePath(B.st[i], pointOf(i), B.bsdfRec[i], B.bsdfWeight[i],
                            S.mis ? B.bsdfPdf[i] : 0.0f))
                B.next.push(i);
            else
                B.ended.push(i);
        }
        // The next rays of the paths that go on.
        if (spawnRaysOfLanes(B.next.data() + before, B.next.n - before)) return;
        for (uint32_t k = before; k < B.next.n; ++k) {
            const uint32_t i = B.next.v[k];
            const Intersection& its = itsOf(i);
            B.ray[i] = spawnRay(its, its.toWorld(B.bsdfRec[i].wo));
        }
    }

    // The next ray of each of n lanes (spawnRay from its vertex along its BSDF sample) over
    // SIMD lanes (geometry/spawn_lanes.h), the same rays bit for bit; false, having spawned
    // nothing, where the CPU has no SIMD target.
    bool spawnRaysOfLanes(const uint32_t* lanes, uint32_t n) {
        using Sp = SpawnLanes;
        LaneArrays<SpawnLanes> a(B.lanes);
        const uint32_t m = runOverRecords(a, n, {Sp::kWoX, Sp::kWoY, Sp::kWoZ});
        for (uint32_t k = 0; k < n; ++k)
            a.set(Sp::kWoX, recordLaneOf(a, lanes[k], k), B.bsdfRec[lanes[k]].wo);
        if (!spawnRays(a.lanes(m))) return false;
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t j = B.recordLanes ? B.fillPos[lanes[k]] : k;
            B.ray[lanes[k]] = Ray3f(a.get(Sp::kOX, j), a.get(Sp::kDX, j), 0.0f, kInfinity);
        }
        return true;
    }

    // Shadow rays; their contributions count where nothing blocks them.
    void traceShadows() {
        for (Lanes* sh : {&B.shadowsFirst, &B.shadowsLater}) {
            if (sh->n == 0) continue;
            accel.occluded(B.shadow.data(), sh->data(), sh->n, sh == &B.shadowsFirst,
                           B.blocked.data());
            for (uint32_t k = 0; k < sh->n; ++k) {
                uint32_t i = sh->v[k];
                if (!B.blocked[i]) B.st[i].L += B.contribution[i];
            }
        }
    }
};

// The stages, over the camera samples `source` hands out: source(slot) fills id[slot] and
// item[slot] (and what `place` reads) of the slot's next sample and returns false when there
// are none left; place(slot, u) sets its film position and weight (PathStages::trace). Every
// finished path goes to sink(slot).
template <bool kGuided, class Source, class Place, class Sink>
void runPathsWith(const Scene& scene, const PathTracer& integrator, const Sampler& sampler,
                  PathBatch::Impl& B, Source&& source, Place&& place, Sink&& sink) {
    PathStages<kGuided> stages(scene, integrator, sampler, B);
    B.freeSlots.clear();
    for (uint32_t i = B.cap; i-- > 0;) B.freeSlots.push(i);
    B.active.clear();
    bool more = true;
    auto finish = [&](uint32_t i) {
        sink(i);
        B.freeSlots.push(i);
    };

    for (;;) {
        // Refill: free slots take the next camera samples.
        B.camera.clear();
        while (more && B.freeSlots.n > 0) {
            uint32_t i = B.freeSlots.v[B.freeSlots.n - 1];
            if (!(more = source(i))) break;
            --B.freeSlots.n;
            B.camera.push(i);
        }
        if (B.camera.n == 0 && B.active.n == 0) break;
        stages.trace(place);
        stages.shade(finish);
        stages.sampleLights();
        stages.sampleBsdfs();
        stages.traceShadows();
        for (uint32_t k = 0; k < B.ended.n; ++k) finish(B.ended.v[k]);
        std::swap(B.active, B.next);
    }
}

template <class Source, class Place, class Sink>
void runPaths(const Scene& scene, const PathTracer& integrator, const Sampler& sampler,
              PathBatch::Impl& B, Source&& source, Place&& place, Sink&& sink) {
    if (integrator.guideSampling().guide)
        runPathsWith<true>(scene, integrator, sampler, B, source, place, sink);
    else
        runPathsWith<false>(scene, integrator, sampler, B, source, place, sink);
}

}  // namespace

void renderRowsWavefront(const Scene& scene, const PathTracer& integrator, const Rect& tile, int y0,
                         int y1, SampleRange range, uint64_t seed, const Sampler& sampler,
                         WeightedTile& out, uint64_t& invalid, PathBatch& batch) {
    PathBatch::Impl& B = *batch.impl_;
    const int width = tile.x1 - tile.x0, height = y1 - y0;
    if (width <= 0 || height <= 0 || range.count() == 0) return;
    for (int y = y0; y < y1; ++y)
        for (int x = tile.x0; x < tile.x1; ++x)
            out.count[out.index(x, y)] += uint32_t(range.count());

    // Work items: pixel after pixel, in 4x4 blocks, each pixel's samples of the range one
    // after another. The paths of a packet then mostly belong to one pixel or to neighbours:
    // their camera rays are one coherent packet, and their later rays leave from nearby
    // points and visit the same BVH nodes, which keeps those in cache on large meshes. Each
    // pixel's share of the sample keys is hashed once (sampler_rng.h's pixelKey), not once
    // per sample.
    struct Cell {
        uint32_t px, py;
        uint64_t key;
    };
    std::vector<Cell> order;
    order.reserve(size_t(width) * size_t(height));
    for (int by = 0; by < height; by += 4)
        for (int bx = 0; bx < width; bx += 4)
            for (int y = by; y < std::min(by + 4, height); ++y)
                for (int x = bx; x < std::min(bx + 4, width); ++x) {
                    const uint32_t px = uint32_t(tile.x0 + x), py = uint32_t(y0 + y);
                    order.push_back({px, py, pixelKey(seed, px, py)});
                }
    // The next item: pixel `cell` of `order` at sample index `index`.
    size_t cell = 0;
    uint64_t index = range.begin;

    auto source = [&](uint32_t i) {
        if (cell >= order.size()) return false;
        const Cell& c = order[cell];
        B.id[i] = SampleId{seed, index, c.px, c.py, sampleKey(c.key, index)};
        if (++index == range.end) index = range.begin, ++cell;
        return true;
    };
    auto sinkIfValid = [&](uint32_t i, auto&& add) {
        const Color3f& L = B.st[i].L;
        // A NaN, infinite or negative sample would poison every pixel it touches and every
        // pass merged after it: count it, drop it.
        if (!L.isValid())
            ++invalid;
        else
            add(L);
    };
    const ReconstructionFilter& filter = *scene.camera()->filter();
    if (const FilterSampler* fs = filter.sampler()) {
        // Importance: each sample's film position drawn from the filter, into its own pixel.
        auto place = [&](uint32_t i, const float* u) {
            FilmSample f = sampleFilm(*fs, B.id[i].px, B.id[i].py, u[0], u[1]);
            B.film[i] = f.pos;
            B.filmWeight[i] = f.weight;
            B.filmNorm[i] = f.norm;
        };
        auto sink = [&](uint32_t i) {
            sinkIfValid(i, [&](const Color3f& L) {
                addSample(out, B.id[i].px, B.id[i].py, B.filmWeight[i], B.filmNorm[i], L);
            });
        };
        runPaths(scene, integrator, sampler, B, source, place, sink);
        return;
    }
    // Splatting: uniform positions in the pixel, each sample over every pixel it reaches.
    const float radius = filter.radius();
    auto place = [&](uint32_t i, const float* u) {
        B.film[i] = Point2f(float(B.id[i].px) + u[0], float(B.id[i].py) + u[1]);
    };
    auto sink = [&](uint32_t i) {
        sinkIfValid(i, [&](const Color3f& L) { splat(out, filter, radius, B.film[i], L); });
    };
    runPaths(scene, integrator, sampler, B, source, place, sink);
}

void tracePaths(const Scene& scene, const PathTracer& integrator, const Sampler& sampler,
                PathBatch& batch, uint64_t count, Point2f extent,
                const std::function<void(uint64_t, SampleId&, Point2f&)>& make,
                const std::function<void(uint64_t, const Color3f&)>& done) {
    PathBatch::Impl& B = *batch.impl_;
    uint64_t next = 0;
    auto source = [&](uint32_t i) {
        if (next >= count) return false;
        B.item[i] = next;
        make(next, B.id[i], B.film[i]);
        ++next;
        return true;
    };
    auto place = [&](uint32_t i, const float* u) {
        B.film[i] = Point2f(B.film[i].x + extent.x * u[0], B.film[i].y + extent.y * u[1]);
    };
    auto sink = [&](uint32_t i) { done(B.item[i], B.st[i].L); };
    runPaths(scene, integrator, sampler, B, source, place, sink);
}

}  // namespace tessera
