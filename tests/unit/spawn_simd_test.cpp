// Continued rays over SIMD lanes (spawnRays, geometry/spawn_lanes.h) are spawnRay's bit for
// bit, on every Highway target this build compiles that the CPU running the test supports:
// reflected and transmitted directions, from hits whose shading normals disagree with their
// triangles.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "simd_targets.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/spawn_lanes.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::bitsOf;

TEST(SpawnSimd, LanesEqualSpawnRayOnEveryTarget) {
    testing::ScratchDir dir;
    dir.write("tent.obj",
              "v -1 0.2 -1\nv 1 0.2 -1\nv 0 1.5 0\nv 1 0.2 1\nv -1 0.2 1\n"
              "vn 0.9 0.1 0\nvn -0.9 0.2 0.3\nvn 0 1 0\nvn -0.1 -1 0\nvn 0.2 -0.9 0.1\n"
              "f 1//1 2//2 3//3\nf 2//2 4//4 3//3\nf 4//4 5//5 3//3\nf 5//5 1//1 3//3\n");
    const std::string xml =
        "<scene><integrator type=\"path_mis\"/>"
        "<camera type=\"perspective\"><integer name=\"width\" value=\"8\"/>"
        "<integer name=\"height\" value=\"8\"/></camera>"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"tent.obj\"/></mesh></scene>";
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "spawn.xml", dir.path()));

    // Hits of rays towards the tent, each with a direction of its own on either side.
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> pos(-3.0f, 3.0f), unit(0.0f, 0x1.fffffep-1f);
    std::vector<Intersection> its;
    std::vector<Vector3f> wo;
    while (its.size() < 3000) {
        Point3f o(pos(rng), 0.3f + std::abs(pos(rng)), pos(rng));
        Intersection h;
        if (!scene->rayIntersect(Ray3f(o, normalize(Point3f(0, 0.6f, 0) - o)), h)) continue;
        Vector3f w = warp::squareToUniformSphere(Point2f(unit(rng), unit(rng)));
        its.push_back(h), wo.push_back(w);
    }
    using Sp = SpawnLanes;
    const size_t n = its.size(), m = (n + kSpawnPad - 1) / kSpawnPad * kSpawnPad;
    std::vector<std::vector<float>> in(Sp::kIns, std::vector<float>(m)), out(Sp::kOuts);
    for (size_t k = 0; k < n; ++k) {
        const Intersection& h = its[k];
        const Vector3f v[] = {h.p,         h.pError,    h.ng,        h.wi,
                              h.shFrame.s, h.shFrame.t, h.shFrame.n, wo[k]};
        for (size_t q = 0; q < 8; ++q)
            for (int c = 0; c < 3; ++c) in[3 * q + size_t(c)][k] = v[q][c];
    }
    const std::string names = testing::forEachSimdTarget([&](const char* target) {
        ASSERT_TRUE(spawnRays(testing::bindLanes<Sp>(in, out, n, m))) << target;
        for (size_t k = 0; k < n; ++k) {
            const Ray3f r = spawnRay(its[k], its[k].toWorld(wo[k]));
            const float scalar[Sp::kOuts] = {r.o.x, r.o.y, r.o.z, r.d.x, r.d.y, r.d.z};
            for (int q = 0; q < Sp::kOuts; ++q)
                ASSERT_EQ(bitsOf(out[size_t(q)][k]), bitsOf(scalar[q]))
                    << target << ", lane " << k << ", output " << q;
        }
    });
    std::printf("targets compared: %s\n", names.c_str());
}

}  // namespace
}  // namespace tessera
