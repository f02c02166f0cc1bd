// Embree picks its code path (ISA: SSE2 ... AVX-512) at run time from the CPU, and each path
// rounds t, u and v its own way (its reciprocal is the CPU's estimate refined once, so even
// one path differs between CPU makers). Here every path this CPU has is forced through the
// device configuration: the primary-ray hits agree within the bounds of hit_agreement.h,
// and `tessera render` (TESSERA_EMBREE_ISA) gives images that agree within a small fraction
// of their Monte Carlo noise. A name Embree does not know, or a path this CPU lacks, is a
// clear error.
#include <embree3/rtcore.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "hit_agreement.h"
#include "tessera/file.h"
#include "tessera/image.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

const char* const kIsas[] = {"sse2", "sse4.2", "avx", "avx2", "avx512"};
const std::string kIsaScene = std::string(TESSERA_SCENES_DIR) + "/cbox/cbox-diffuse.xml";

// A device forced to `isa`, or null where this CPU lacks it.
RTCDevice forcedDevice(const std::string& isa) { return rtcNewDevice(("isa=" + isa).c_str()); }

std::vector<std::string> supportedIsas() {
    std::vector<std::string> out;
    for (const char* isa : kIsas)
        if (RTCDevice d = forcedDevice(isa)) {
            out.push_back(isa);
            rtcReleaseDevice(d);
        }
    return out;
}

// The scene's triangles in a BVH of that device, with the flags Accel uses (robust, high
// quality).
RTCScene rawScene(RTCDevice device, const Scene& scene) {
    RTCScene s = rtcNewScene(device);
    rtcSetSceneFlags(s, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_HIGH);
    for (const auto& m : scene.meshes()) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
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

test::PrimaryHit traceRaw(RTCScene s, const Ray3f& ray) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = ray.o.x, rh.ray.org_y = ray.o.y, rh.ray.org_z = ray.o.z;
    rh.ray.dir_x = ray.d.x, rh.ray.dir_y = ray.d.y, rh.ray.dir_z = ray.d.z;
    rh.ray.tnear = ray.mint, rh.ray.tfar = ray.maxt, rh.ray.time = 0;
    rh.ray.mask = 0xFFFFFFFFu, rh.ray.id = 0, rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(s, &ctx, &rh);
    test::PrimaryHit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
    h.hit = true;
    h.geom = rh.hit.geomID;
    h.prim = rh.hit.primID;
    h.t = rh.ray.tfar;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    return h;
}

TEST(EmbreeIsa, PrimaryHitsAgreeAcrossCodePaths) {
    std::vector<std::string> isas = supportedIsas();
    if (isas.size() < 2) GTEST_SKIP() << "this CPU has one Embree code path only";
    auto scene = loadScene(kIsaScene);
    std::vector<std::vector<test::PrimaryHit>> hits;
    for (const std::string& isa : isas) {
        RTCDevice d = forcedDevice(isa);
        ASSERT_NE(d, nullptr) << isa;
        RTCScene s = rawScene(d, *scene);
        hits.push_back(
            test::primaryHits(*scene->camera(), 2, [&](const Ray3f& r) { return traceRaw(s, r); }));
        rtcReleaseScene(s);
        rtcReleaseDevice(d);
    }
    // Each against the widest path, which is what Embree picks by itself.
    for (size_t i = 0; i + 1 < isas.size(); ++i) {
        test::HitAgreement h = test::compareHits(hits[i], hits.back());
        std::cout << isas[i] << " vs " << isas.back() << ": " << h.summary() << "\n";
        EXPECT_GT(h.bothHit, h.rays / 2) << isas[i] << ": " << h.summary();
        EXPECT_LE(h.hitMissDiffer, h.rays / 1000) << isas[i] << ": " << h.summary();
        EXPECT_LE(h.primDiffer, h.rays / 1000) << isas[i] << ": " << h.summary();
        EXPECT_LE(h.maxRelT, 1e-5) << isas[i] << ": " << h.summary();
    }
}

int runTessera(const std::string& env, const std::string& args, const testing::ScratchDir& dir,
               std::string* err = nullptr) {
    std::string errFile = dir.file("stderr.txt");
    std::string cmd =
        env + " \"" + TESSERA_BIN + "\" " + args + " >/dev/null 2>\"" + errFile + "\"";
    int st = std::system(cmd.c_str());
    if (err) *err = readWholeFile(errFile).value_or("");
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

TEST(EmbreeIsa, ImagesAgreeStatisticallyAcrossCodePaths) {
    std::vector<std::string> isas = supportedIsas();
    if (isas.size() < 2) GTEST_SKIP() << "this CPU has one Embree code path only";
    testing::ScratchDir dir;
    auto render = [&](const std::string& isa, int seed) {
        std::string out = dir.file(isa + "-" + std::to_string(seed) + ".exr");
        std::string err;
        int rc = runTessera("TESSERA_EMBREE_ISA=" + isa,
                            "render \"" + kIsaScene +
                                "\" --integrator path_mis --spp 8 --threads 2 "
                                "--resolution 64x64 --seed " +
                                std::to_string(seed) + " -o \"" + out + "\"",
                            dir, &err);
        EXPECT_EQ(rc, 0) << isa << ": " << err;
        return readExr(out);
    };
    Image widest = render(isas.back(), 1);
    ImageDiff noise = compareImages(render(isas.back(), 2), widest);
    EXPECT_GT(noise.relmse, 0);
    for (size_t i = 0; i + 1 < isas.size(); ++i) {
        ImageDiff d = compareImages(render(isas[i], 1), widest);
        std::cout << isas[i] << " vs " << isas.back() << " image: relMSE " << d.relmse << ", "
                  << d.differingPixels << " of " << d.pixels
                  << " pixels differ; another seed: relMSE " << noise.relmse << "\n";
        EXPECT_LT(d.relmse, 0.05 * noise.relmse) << isas[i];
    }
}

TEST(EmbreeIsa, UnknownOrUnsupportedIsaIsAClearError) {
    testing::ScratchDir dir;
    std::string args =
        "render \"" + kIsaScene + "\" --spp 1 --resolution 8x8 -o \"" + dir.file("a.exr") + "\"";
    std::string err;
    EXPECT_NE(runTessera("TESSERA_EMBREE_ISA=avx3", args, dir, &err), 0);
    EXPECT_NE(err.find("unknown Embree ISA \"avx3\""), std::string::npos) << err;
    std::vector<std::string> isas = supportedIsas();
    for (const char* isa : kIsas)
        if (std::find(isas.begin(), isas.end(), isa) == isas.end()) {
            EXPECT_NE(runTessera(std::string("TESSERA_EMBREE_ISA=") + isa, args, dir, &err), 0);
            EXPECT_NE(err.find("this CPU cannot run Embree's " + std::string(isa) + " code"),
                      std::string::npos)
                << err;
        }
}

}  // namespace
}  // namespace tessera
