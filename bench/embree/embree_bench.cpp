// Embree's own limit against what Tessera's integrators trace, on the same geometry, and
// scene load + BVH build against a raw Embree build.
//
//   tessera-bench-embree --scene S.xml [--integrator path_mis] [--spp 8] [--threads 2]
//                        [--rays N] [--reps R] [--quick] [--json FILE]
//
// 1. Load: loadScene (XML + OBJ parsing + Tessera's BVH build), a second build of Tessera's
//    Accel from the loaded meshes, and raw Embree builds of the same triangles (Tessera's
//    flags: robust, high quality; and Embree's defaults).
// 2. Raw rays on the raw scene built with Tessera's flags, --threads threads each tracing its
//    share of a fixed ray set:
//      intersect1 / intersect16 (incoherent): origins uniform in the scene's bounding box,
//        directions uniform on the sphere (like the secondary rays of a path tracer);
//      occluded1 / occluded16 (incoherent): from the hits of those rays to uniform points on
//        the emitting meshes (shadow rays of next-event estimation);
//      intersect16 / occluded16 (coherent): 4x4 pixel blocks of the scene's camera, and
//        shadow rays from those hits to a light point each, with the coherent context flag.
//    The packet results are checked against the single-ray results (same hits). The packet
//    kinds are timed again on a scene built without robust traversal (Mitsuba 3's flags).
// 3. The integrator: renderLocal at --spp with the ray counter of the Accel wrapper
//    (rayCounts()): closest-hit and shadow rays per second, and the ratio of the time raw
//    Embree needs for the same rays, each kind at the rate of the call the renderer uses for
//    it (coherent or incoherent packets, single rays), to the render time; and that raw
//    time per camera sample in CPU seconds, with and without robust traversal.
// Each timed figure is the median of --reps runs, with min and max. --quick (the ctest)
// shrinks everything to a smoke run; the consistency checks still apply, and the exit
// status is 1 when one fails.
#include <embree3/rtcore.h>
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>
#include <vector>

#include "tessera/render/camera/camera.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/render.h"
#include "tessera/render/render/wavefront.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

using namespace tessera;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Stat {
    double median = 0, min = 0, max = 0;
};

Stat stat(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    Stat s;
    s.min = v.front();
    s.max = v.back();
    size_t n = v.size();
    s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    return s;
}

// VmRSS of this process (Linux /proc), 0 where unavailable.
size_t residentBytes() {
    std::ifstream f("/proc/self/status");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("VmRSS:", 0) == 0) return size_t(std::stoull(line.substr(6))) * 1024;
    return 0;
}

nlohmann::json toJson(const Stat& s) {
    return {{"median", s.median}, {"min", s.min}, {"max", s.max}};
}

// Tessera's flags: robust traversal and a high-quality build; Embree's defaults: neither;
// HighQualityOnly: the high-quality build without robust traversal.
enum class RawFlags { Tessera, Defaults, HighQualityOnly };

RTCScene rawScene(const Scene& scene, RawFlags flags) {
    RTCScene s = rtcNewScene(embreeDevice());
    if (flags == RawFlags::Tessera) rtcSetSceneFlags(s, RTC_SCENE_FLAG_ROBUST);
    if (flags != RawFlags::Defaults) rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_HIGH);
    for (const auto& m : scene.meshes()) {
        RTCGeometry g = rtcNewGeometry(embreeDevice(), RTC_GEOMETRY_TYPE_TRIANGLE);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                   m->positionData(), 0, 3 * sizeof(float), m->vertexCount());
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, m->indexData(), 0,
                                   3 * sizeof(uint32_t), m->triangleCount());
        rtcCommitGeometry(g);
        rtcAttachGeometry(s, g);
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(s);
    return s;
}

struct RaySet {
    std::vector<RTCRay> rays;
};

RTCRay makeRay(const Point3f& o, const Vector3f& d, float tnear, float tfar) {
    RTCRay r;
    r.org_x = o.x, r.org_y = o.y, r.org_z = o.z;
    r.dir_x = d.x, r.dir_y = d.y, r.dir_z = d.z;
    r.tnear = tnear;
    r.tfar = tfar;
    r.time = 0;
    r.mask = 0xFFFFFFFFu;
    r.id = 0;
    r.flags = 0;
    return r;
}

RTCRayHit hit1(RTCScene s, const RTCRay& r, RTCIntersectContext* ctx) {
    RTCRayHit rh;
    rh.ray = r;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(s, ctx, &rh);
    return rh;
}

// Runs `body(begin, end)` over [0, n) split in `threads` contiguous chunks (multiples of 16).
template <class F>
double parallel(size_t n, int threads, F body) {
    auto t0 = Clock::now();
    std::vector<std::thread> th;
    size_t chunk = (n / threads + 15) / 16 * 16;
    for (int i = 0; i < threads; ++i) {
        size_t b = std::min(n, i * chunk), e = std::min(n, (i + 1) * chunk);
        th.emplace_back([=] { body(b, e); });
    }
    for (auto& t : th) t.join();
    return since(t0);
}

void fill16(RTCRayHit16& p, const RTCRay* r, int* valid) {
    for (int k = 0; k < 16; ++k) {
        valid[k] = -1;
        p.ray.org_x[k] = r[k].org_x, p.ray.org_y[k] = r[k].org_y, p.ray.org_z[k] = r[k].org_z;
        p.ray.dir_x[k] = r[k].dir_x, p.ray.dir_y[k] = r[k].dir_y, p.ray.dir_z[k] = r[k].dir_z;
        p.ray.tnear[k] = r[k].tnear, p.ray.tfar[k] = r[k].tfar, p.ray.time[k] = 0;
        p.ray.mask[k] = 0xFFFFFFFFu, p.ray.id[k] = 0, p.ray.flags[k] = 0;
        p.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        p.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
}

void fill16(RTCRay16& p, const RTCRay* r, int* valid) {
    for (int k = 0; k < 16; ++k) {
        valid[k] = -1;
        p.org_x[k] = r[k].org_x, p.org_y[k] = r[k].org_y, p.org_z[k] = r[k].org_z;
        p.dir_x[k] = r[k].dir_x, p.dir_y[k] = r[k].dir_y, p.dir_z[k] = r[k].dir_z;
        p.tnear[k] = r[k].tnear, p.tfar[k] = r[k].tfar, p.time[k] = 0;
        p.mask[k] = 0xFFFFFFFFu, p.id[k] = 0, p.flags[k] = 0;
    }
}

// Per kind of ray: results of one traversal, for the packet-vs-single check.
struct Results {
    std::vector<uint32_t> prim;  // closest hit: geomID * 2^24 + primID (or ~0); shadow: 0/1
};

Results trace1(RTCScene s, const std::vector<RTCRay>& rays, bool shadow, int threads,
               double* secs) {
    Results res;
    res.prim.resize(rays.size());
    *secs = parallel(rays.size(), threads, [&](size_t b, size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (size_t i = b; i < e; ++i) {
            if (shadow) {
                RTCRay r = rays[i];
                rtcOccluded1(s, &ctx, &r);
                res.prim[i] = r.tfar < 0;
            } else {
                RTCRayHit h = hit1(s, rays[i], &ctx);
                res.prim[i] = h.hit.geomID == RTC_INVALID_GEOMETRY_ID
                                  ? ~0u
                                  : (h.hit.geomID << 24) ^ h.hit.primID;
            }
        }
    });
    return res;
}

Results trace16(RTCScene s, const std::vector<RTCRay>& rays, bool shadow, bool coherent,
                int threads, double* secs) {
    Results res;
    res.prim.resize(rays.size());
    *secs = parallel(rays.size(), threads, [&](size_t b, size_t e) {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        if (coherent) ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        alignas(64) int valid[16];
        for (size_t i = b; i + 16 <= e; i += 16) {
            if (shadow) {
                RTCRay16 p;
                fill16(p, &rays[i], valid);
                rtcOccluded16(valid, s, &ctx, &p);
                for (int k = 0; k < 16; ++k) res.prim[i + k] = p.tfar[k] < 0;
            } else {
                RTCRayHit16 p;
                fill16(p, &rays[i], valid);
                rtcIntersect16(valid, s, &ctx, &p);
                for (int k = 0; k < 16; ++k)
                    res.prim[i + k] = p.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID
                                          ? ~0u
                                          : (p.hit.geomID[k] << 24) ^ p.hit.primID[k];
            }
        }
    });
    return res;
}

double mismatch(const Results& a, const Results& b) {
    size_t n = 0;
    for (size_t i = 0; i < a.prim.size(); ++i) n += a.prim[i] != b.prim[i];
    return double(n) / double(a.prim.size());
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Raw Embree ray rates against the rays Tessera's integrators trace"};
    std::string scenePath, integrator, jsonPath;
    uint64_t spp = 8;
    int threads = 2, reps = 5;
    size_t nRays = size_t(1) << 21;
    bool quick = false;
    int tileSize = 32;
    uint64_t passSpp = 8;
    app.add_option("--scene", scenePath, "Scene XML (Nori format)")->required();
    app.add_option("--integrator", integrator,
                   "Replace the scene's integrator (its parameters, e.g. maxDepth, are dropped)");
    app.add_option("--spp", spp, "Samples per pixel of the counted render");
    app.add_option("--threads", threads, "Threads for rays and render")->check(CLI::PositiveNumber);
    app.add_option("--rays", nRays, "Rays per kind and run");
    app.add_option("--reps", reps, "Runs per figure (median, min, max)")
        ->check(CLI::PositiveNumber);
    app.add_option("--tile", tileSize, "Tile size for the tile-bytes figure")
        ->check(CLI::PositiveNumber);
    app.add_option("--pass-spp", passSpp, "Samples per pass for the tile-bytes figure");
    app.add_flag("--quick", quick, "Smoke run: few rays, one run, a 32x32 render at 1 spp");
    app.add_option("--json", jsonPath, "Also write the figures as JSON");
    CLI11_PARSE(app, argc, argv);
    if (quick) nRays = 1 << 14, reps = 1, spp = 1, passSpp = 1;
    nRays = std::max<size_t>(nRays / 16 * 16, 16);

    bool ok = true;
    nlohmann::json out;
    out["scene"] = scenePath;
    out["threads"] = threads;

    // --- 1. load and builds
    ParseOptions po;
    po.integratorOverride = integrator;
    if (quick) po.widthOverride = po.heightOverride = 32;
    std::vector<double> loadT;
    std::shared_ptr<Scene> scene;
    for (int i = 0; i < (quick ? 1 : std::min(reps, 3)); ++i) {
        scene.reset();
        auto t0 = Clock::now();
        try {
            scene = loadScene(scenePath, po);
        } catch (const std::exception& e) {
            fmt::print(stderr, "tessera-bench-embree: {}\n", e.what());
            return 2;
        }
        loadT.push_back(since(t0));
    }
    size_t tris = 0, meshBytes = 0;
    for (const auto& m : scene->meshes()) tris += m->triangleCount(), meshBytes += m->memoryBytes();
    std::vector<double> accelT, rawHighT, rawDefT;
    for (int i = 0; i < reps; ++i) {
        auto t0 = Clock::now();
        {
            Accel a;
            for (const auto& m : scene->meshes()) a.addMesh(m.get());
            a.build();
            accelT.push_back(since(t0));
        }
        t0 = Clock::now();
        RTCScene r = rawScene(*scene, RawFlags::Tessera);
        rawHighT.push_back(since(t0));
        rtcReleaseScene(r);
        t0 = Clock::now();
        r = rawScene(*scene, RawFlags::Defaults);
        rawDefT.push_back(since(t0));
        rtcReleaseScene(r);
    }
    out["triangles"] = tris;
    out["mesh_bytes"] = meshBytes;
    out["load_seconds"] = toJson(stat(loadT));
    out["accel_build_seconds"] = toJson(stat(accelT));
    out["raw_build_seconds_tessera_flags"] = toJson(stat(rawHighT));
    out["raw_build_seconds_default"] = toJson(stat(rawDefT));
    fmt::print("{}: {} triangles, {:.1f} MiB mesh data\n", scenePath, tris, meshBytes / 1048576.0);
    fmt::print(
        "  loadScene {:.3f} s; Tessera Accel build {:.3f} s; raw Embree build {:.3f} s "
        "(robust, high), {:.3f} s (defaults)\n",
        stat(loadT).median, stat(accelT).median, stat(rawHighT).median, stat(rawDefT).median);

    // --- 2. raw rays
    size_t rss0 = residentBytes();
    RTCScene raw = rawScene(*scene, RawFlags::Tessera);
    // What the BVH (and Embree's build-time pools it keeps) adds to the process, for the
    // worker-memory figure: the mesh arrays are shared, not copied.
    out["raw_bvh_resident_bytes"] = residentBytes() > rss0 ? residentBytes() - rss0 : 0;
    fmt::print("  raw Embree scene (robust, high) adds {:.1f} MiB resident\n",
               out["raw_bvh_resident_bytes"].get<double>() / 1048576.0);
    RTCBounds bb;
    rtcGetSceneBounds(raw, &bb);
    Vector3f ext(bb.upper_x - bb.lower_x, bb.upper_y - bb.lower_y, bb.upper_z - bb.lower_z);
    float scale = std::max({ext.x, ext.y, ext.z});
    float eps = 1e-4f * scale;
    std::mt19937 rng(12345);
    std::uniform_real_distribution<float> U(0.0f, 1.0f);
    auto inBox = [&] {
        // Slightly inside, so that closed boxes (the Cornell box) keep the origins inside.
        return Point3f(bb.lower_x + ext.x * (0.01f + 0.98f * U(rng)),
                       bb.lower_y + ext.y * (0.01f + 0.98f * U(rng)),
                       bb.lower_z + ext.z * (0.01f + 0.98f * U(rng)));
    };
    auto onSphere = [&] {
        float z = 1 - 2 * U(rng), phi = 2 * float(M_PI) * U(rng),
              r = std::sqrt(std::max(0.0f, 1 - z * z));
        return Vector3f(r * std::cos(phi), r * std::sin(phi), z);
    };
    std::vector<const Mesh*> lights;
    for (const auto& m : scene->meshes())
        if (m->emitter()) lights.push_back(m.get());
    auto lightPoint = [&](const Point3f& fallback) {
        if (lights.empty()) return fallback;
        const Mesh* m = lights[std::min(lights.size() - 1, size_t(U(rng) * lights.size()))];
        return m->samplePosition(Point2f(U(rng), U(rng))).p;
    };
    auto shadowRay = [&](const Point3f& p, const Point3f& q) {
        // Unnormalised direction: tfar = 1 ends the segment at the light point.
        return makeRay(p, q - p, eps / std::max(1e-6f, norm(q - p)), 1.0f - 1e-4f);
    };

    std::vector<RTCRay> incoherent(nRays), shadow(nRays), camera, camShadow;
    {
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (auto& r : incoherent) r = makeRay(inBox(), onSphere(), 0.0f, kInfinity);
        for (size_t i = 0; i < nRays; ++i) {
            RTCRayHit h = hit1(raw, incoherent[i], &ctx);
            Point3f o(h.ray.org_x, h.ray.org_y, h.ray.org_z);
            Vector3f d(h.ray.dir_x, h.ray.dir_y, h.ray.dir_z);
            // Step back from the surface along the ray: the shadow ray starts on the lit side.
            Point3f p = h.hit.geomID == RTC_INVALID_GEOMETRY_ID ? o : o + d * (h.ray.tfar * 0.999f);
            shadow[i] = shadowRay(p, lightPoint(p));
        }
        // Camera rays in 4x4 pixel blocks, jittered, block after block over the image until
        // nRays, as the wavefront renderer traces them; shadow rays from their hits to a
        // light point of each ray's own, as its next event estimation draws them.
        const Camera* cam = scene->camera();
        int W = cam->width(), H = cam->height();
        size_t blocksX = std::max(1, W / 4), blocksY = std::max(1, H / 4);
        for (size_t blk = 0; camera.size() < nRays; ++blk) {
            size_t bx = blk % blocksX, by = (blk / blocksX) % blocksY;
            for (int k = 0; k < 16; ++k) {
                Ray3f ray;
                cam->sampleRay(
                    ray, Point2f(float(bx * 4 + k % 4) + U(rng), float(by * 4 + k / 4) + U(rng)),
                    Point2f(0.5f, 0.5f));
                RTCRay r = makeRay(ray.o, ray.d, ray.mint, ray.maxt);
                camera.push_back(r);
                RTCRayHit h = hit1(raw, r, &ctx);
                Point3f p =
                    ray.o +
                    ray.d * (h.hit.geomID == RTC_INVALID_GEOMETRY_ID ? 1.0f : h.ray.tfar * 0.999f);
                camShadow.push_back(shadowRay(p, lightPoint(p)));
            }
        }
    }

    struct Kind {
        const char* name;
        const std::vector<RTCRay>* rays;
        bool shadow, packet, coherent;
        const char* single;  // packets: the single-ray kind on the same rays
    };
    std::vector<Kind> kinds = {
        {"intersect1_incoherent", &incoherent, false, false, false, nullptr},
        {"intersect16_incoherent", &incoherent, false, true, false, "intersect1_incoherent"},
        {"intersect1_camera", &camera, false, false, false, nullptr},
        {"intersect16_camera_coherent", &camera, false, true, true, "intersect1_camera"},
        {"occluded1_incoherent", &shadow, true, false, false, nullptr},
        {"occluded16_incoherent", &shadow, true, true, false, "occluded1_incoherent"},
        {"occluded1_camera_shadow", &camShadow, true, false, false, nullptr},
        {"occluded16_camera_shadow_coherent", &camShadow, true, true, true,
         "occluded1_camera_shadow"},
    };
    nlohmann::json rayJ;
    std::map<std::string, Results> single;
    fmt::print("  raw Embree, {} threads, {} rays per run (median of {}, min-max):\n", threads,
               nRays, reps);
    for (const Kind& k : kinds) {
        std::vector<double> rates;
        Results res;
        for (int i = 0; i < reps; ++i) {
            double s = 0;
            res = k.packet ? trace16(raw, *k.rays, k.shadow, k.coherent, threads, &s)
                           : trace1(raw, *k.rays, k.shadow, threads, &s);
            rates.push_back(double(k.rays->size()) / s);
        }
        Stat st = stat(rates);
        nlohmann::json j = toJson(st);
        size_t hits = 0;
        for (uint32_t p : res.prim) hits += k.shadow ? p : (p != ~0u);
        j["hit_fraction"] = double(hits) / res.prim.size();
        if (!k.packet) {
            single[k.name] = res;
        } else {
            std::string b = k.single;
            double mm = mismatch(res, single.at(b));
            j["mismatch_vs_single"] = mm;
            // Packets and single rays run the same watertight (robust) test; only ties at
            // shared edges may differ.
            if (mm > 1e-3) {
                fmt::print(stderr, "FAIL: {} differs from {} on {:.3g}% of the rays\n", k.name, b,
                           100 * mm);
                ok = false;
            }
        }
        rayJ[k.name] = j;
        fmt::print("    {:<36} {:8.2f} M rays/s ({:.2f}-{:.2f}), hits {:.0f}%\n", k.name,
                   st.median / 1e6, st.min / 1e6, st.max / 1e6,
                   100 * j["hit_fraction"].get<double>());
    }
    if (rayJ["intersect1_incoherent"]["hit_fraction"].get<double>() <= 0) {
        fmt::print(stderr, "FAIL: no random ray hit the scene\n");
        ok = false;
    }
    out["raw_rays_per_second"] = rayJ;
    rtcReleaseScene(raw);

    // The packet kinds again on the same triangles without robust traversal (Mitsuba 3's
    // flags): what the robustness the renderer keeps costs in traversal alone.
    RTCScene fast = rawScene(*scene, RawFlags::HighQualityOnly);
    nlohmann::json fastJ;
    for (const Kind& k : kinds) {
        if (!k.packet) continue;
        std::vector<double> rates;
        for (int i = 0; i < reps; ++i) {
            double s = 0;
            trace16(fast, *k.rays, k.shadow, k.coherent, threads, &s);
            rates.push_back(double(k.rays->size()) / s);
        }
        Stat st = stat(rates);
        fastJ[k.name] = toJson(st);
        fmt::print("    {:<36} {:8.2f} M rays/s ({:.2f}-{:.2f}) without robust traversal\n", k.name,
                   st.median / 1e6, st.min / 1e6, st.max / 1e6);
    }
    out["raw_rays_per_second_not_robust"] = fastJ;
    rtcReleaseScene(fast);

    // --- 3. the integrator's own rays
    LocalRenderOptions o;
    o.threads = threads;
    o.spp = spp;
    renderLocal(*scene, o);  // warm-up (first-touch allocations, thread pool)
    std::vector<double> secs, ratio;
    RayCounts d;
    uint64_t samples = 0;
    // Each kind of ray the renderer traces against the raw call it uses for it: camera rays in
    // coherent packets, other closest-hit rays in incoherent packets, shadow rays of the
    // first vertex in packets flagged coherent and later ones in incoherent packets; rays
    // traced one at a time (the scalar integrators) against the single-ray calls.
    auto rawSecondsAt = [&](const RayCounts& c, const nlohmann::json& rates) {
        auto rate = [&](const char* k) {
            // Single-ray kinds are timed on the robust scene only.
            return (rates.contains(k) ? rates : rayJ)[k]["median"].get<double>();
        };
        uint64_t i1 = c.intersect - c.intersectCoherent - c.intersectIncoherent;
        uint64_t o1 = c.occluded - c.occludedCoherent - c.occludedIncoherent;
        return double(c.intersectCoherent) / rate("intersect16_camera_coherent") +
               double(c.intersectIncoherent) / rate("intersect16_incoherent") +
               double(i1) / rate("intersect1_incoherent") +
               double(c.occludedCoherent) / rate("occluded16_camera_shadow_coherent") +
               double(c.occludedIncoherent) / rate("occluded16_incoherent") +
               double(o1) / rate("occluded1_incoherent");
    };
    auto rawSeconds = [&](const RayCounts& c) { return rawSecondsAt(c, rayJ); };
    std::vector<double> inStreams;  // CPU seconds per sample inside Accel's stream calls
    setStreamTiming(true);
    for (int i = 0; i < reps; ++i) {
        RayCounts c0 = rayCounts();
        auto t0 = Clock::now();
        LocalRenderResult r = renderLocal(*scene, o);
        double s = since(t0);
        RayCounts c1 = rayCounts();
        d.intersect = c1.intersect - c0.intersect;
        d.occluded = c1.occluded - c0.occluded;
        d.intersectCoherent = c1.intersectCoherent - c0.intersectCoherent;
        d.intersectIncoherent = c1.intersectIncoherent - c0.intersectIncoherent;
        d.occludedCoherent = c1.occludedCoherent - c0.occludedCoherent;
        d.occludedIncoherent = c1.occludedIncoherent - c0.occludedIncoherent;
        d.streamNanos = c1.streamNanos - c0.streamNanos;
        samples = r.accumulator.totalSamples();
        secs.push_back(s);
        ratio.push_back(rawSeconds(d) / s);
        inStreams.push_back(double(d.streamNanos) * 1e-9 / double(samples));
    }
    setStreamTiming(false);
    if (d.intersect < samples) {
        fmt::print(stderr, "FAIL: the ray counter saw {} closest-hit rays for {} camera samples\n",
                   d.intersect, samples);
        ok = false;
    }
    Stat st = stat(secs), rs = stat(ratio);
    double rays = double(d.intersect + d.occluded);
    nlohmann::json ij;
    ij["integrator"] = integrator.empty() ? "the scene's" : integrator;
    ij["spp"] = spp;
    ij["samples"] = samples;
    ij["intersect_rays"] = d.intersect;
    ij["occluded_rays"] = d.occluded;
    ij["intersect_rays_coherent_packets"] = d.intersectCoherent;
    ij["intersect_rays_incoherent_packets"] = d.intersectIncoherent;
    ij["occluded_rays_coherent_packets"] = d.occludedCoherent;
    ij["occluded_rays_incoherent_packets"] = d.occludedIncoherent;
    ij["render_seconds"] = toJson(st);
    ij["rays_per_second"] = toJson(Stat{rays / st.median, rays / st.max, rays / st.min});
    ij["ratio_to_raw"] = toJson(rs);
    // Raw Embree's CPU time per camera sample for this mix of rays (its rates were measured
    // with all `threads` busy): the time a sample would take if nothing but traversal cost.
    ij["raw_cpu_seconds_per_sample"] = rawSeconds(d) * threads / double(samples);
    ij["raw_cpu_seconds_per_sample_not_robust"] =
        rawSecondsAt(d, fastJ) * threads / double(samples);
    // The render's own rays as it traced them: CPU time per sample inside Accel's stream
    // calls (Embree and the packets' copies in and out), and its share of the render's CPU.
    ij["stream_cpu_seconds_per_sample"] = toJson(stat(inStreams));
    ij["stream_share_of_render"] = stat(inStreams).median * double(samples) / (st.median * threads);
    // Each render thread of the wavefront core holds one path batch of fixed capacity.
    const size_t pathState =
        scene->integrator()->pathTracer() ? PathBatch().memoryBytes() : size_t(0);
    ij["path_state_bytes_per_thread"] = pathState;
    out["integrator"] = ij;
    fmt::print(
        "  {} at {} spp: {:.2f} closest-hit + {:.2f} shadow rays per sample, "
        "{:.2f} M rays/s ({:.3f} s render)\n",
        integrator.empty() ? "the scene's integrator" : integrator, spp,
        double(d.intersect) / samples, double(d.occluded) / samples, rays / st.median / 1e6,
        st.median);
    fmt::print(
        "  integrator rays/s against the raw calls it uses for each kind of ray: "
        "{:.2f} ({:.2f}-{:.2f}); raw Embree alone would take {:.0f} ns of CPU per sample "
        "({:.0f} ns without robust traversal)\n",
        rs.median, rs.min, rs.max, ij["raw_cpu_seconds_per_sample"].get<double>() * 1e9,
        ij["raw_cpu_seconds_per_sample_not_robust"].get<double>() * 1e9);
    fmt::print(
        "  inside the stream calls (Embree and packet copies): {:.0f} ns of CPU per sample, "
        "{:.0f}% of the render's CPU\n",
        ij["stream_cpu_seconds_per_sample"]["median"].get<double>() * 1e9,
        100 * ij["stream_share_of_render"].get<double>());
    if (pathState > 0)
        fmt::print("  path state: {:.0f} KiB per render thread ({} paths)\n",
                   double(pathState) / 1024, PathBatch::kDefaultCapacity);
    // --- 4. bytes of a (tile, pass) result as a worker ships it: every tile of the image
    // rendered for one pass of --pass-spp samples and EXR-encoded (the CompleteWork payload;
    // gRPC framing adds a few dozen bytes).
    {
        int W = scene->camera()->width(), H = scene->camera()->height();
        auto tiles = makeTiles(W, H, tileSize);
        size_t bytes = 0;
        auto sampler = scene->sampler()->clone();
        for (const Rect& t : tiles) {
            WeightedTile w;
            renderTile(*scene, t, SampleRange{0, passSpp}, 1, *sampler, w);
            bytes += encodeTileExr(w).size();
        }
        out["tile_bytes"] = {{"tile_size", tileSize},
                             {"pass_spp", passSpp},
                             {"tiles", tiles.size()},
                             {"mean_bytes", double(bytes) / tiles.size()}};
        fmt::print(
            "  tile result: {:.0f} bytes per {}x{} tile and pass of {} spp (EXR, mean of {} "
            "tiles)\n",
            double(bytes) / tiles.size(), tileSize, tileSize, passSpp, tiles.size());
    }
    out["ok"] = ok;
    if (!jsonPath.empty()) std::ofstream(jsonPath) << out.dump(2) << "\n";
    fmt::print("{}\n", ok ? "OK" : "FAILED");
    return ok ? 0 : 1;
}
