// Hit records over SIMD lanes (fillHits, geometry/hit_lanes.h) are Accel::fill's bit for bit,
// on every Highway target this build compiles that the CPU running the test supports: meshes
// with and without vertex normals, shading normals that disagree with the view (bent by
// viewConsistentNormal), vertex normals that nearly cancel, and rays that start on the surface
// they hit.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "simd_targets.h"
#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/hit_lanes.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::bitsOf;

std::shared_ptr<Scene> scene(const testing::ScratchDir& dir) {
    // No vertex normals.
    dir.write("floor.obj", "v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nf 1 2 3 4\n");
    // Vertex normals tilted far from the faces (some views fall below the shading horizon),
    // one of them against the others (interpolated normals that nearly cancel between them).
    dir.write("tent.obj",
              "v -1 0.2 -1\nv 1 0.2 -1\nv 0 1.5 0\nv 1 0.2 1\nv -1 0.2 1\n"
              "vn 0.9 0.1 0\nvn -0.9 0.2 0.3\nvn 0 1 0\nvn -0.1 -1 0\nvn 0.2 -0.9 0.1\n"
              "f 1//1 2//2 3//3\nf 2//2 4//4 3//3\nf 4//4 5//5 3//3\nf 5//5 1//1 3//3\n");
    std::string xml =
        "<scene><integrator type=\"path_mis\"/>"
        "<camera type=\"perspective\"><integer name=\"width\" value=\"8\"/>"
        "<integer name=\"height\" value=\"8\"/></camera>"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"floor.obj\"/></mesh>"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"tent.obj\"/></mesh></scene>";
    return std::static_pointer_cast<Scene>(loadSceneString(xml, "hits.xml", dir.path()));
}

// Rays from around the tent towards it, and rays started on the hit points they found (the
// blocked-ray case of Accel::fill), with their hits.
void raysAndHits(const Accel& accel, std::vector<Ray3f>& rays, std::vector<RayHit>& hits) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> pos(-3.0f, 3.0f), height(0.05f, 3.0f), jitter(-1, 1);
    std::vector<Ray3f> cast;
    for (int k = 0; k < 4000; ++k) {
        Point3f o(pos(rng), height(rng), pos(rng));
        Point3f target(0.8f * jitter(rng), 0.2f + 0.6f * (jitter(rng) + 1), 0.8f * jitter(rng));
        cast.emplace_back(o, normalize(target - o));
    }
    std::vector<uint32_t> lanes(cast.size());
    for (uint32_t k = 0; k < lanes.size(); ++k) lanes[k] = k;
    std::vector<RayHit> found(cast.size());
    accel.intersect(cast.data(), lanes.data(), uint32_t(lanes.size()), false, found.data());
    for (size_t k = 0; k < cast.size(); ++k) {
        if (!found[k].found()) continue;
        rays.push_back(cast[k]), hits.push_back(found[k]);
        // The same hit seen by a ray that starts on the hit point itself.
        Ray3f on(cast[k](found[k].t), cast[k].d);
        rays.push_back(on), hits.push_back(found[k]);
    }
}

TEST(HitSimd, LanesEqualAccelFillOnEveryTarget) {
    testing::ScratchDir dir;
    auto s = scene(dir);
    const Accel& accel = s->accel();
    std::vector<Ray3f> rays;
    std::vector<RayHit> hits;
    raysAndHits(accel, rays, hits);
    ASSERT_GT(hits.size(), 2000u);

    using H = HitLanes;
    const size_t n = hits.size(), m = (n + kHitPad - 1) / kHitPad * kHitPad;
    std::vector<std::vector<float>> in(H::kIns, std::vector<float>(m)), out(H::kOuts);
    for (size_t k = 0; k < n; ++k) {
        const Mesh& mesh = *accel.meshOf(hits[k].geomID);
        const uint32_t* t = mesh.triangle(hits[k].primID);
        const Vector3f v[] = {mesh.position(t[0]),
                              mesh.position(t[1]),
                              mesh.position(t[2]),
                              mesh.hasNormals() ? mesh.normal(t[0]) : Vector3f(0.0f),
                              mesh.hasNormals() ? mesh.normal(t[1]) : Vector3f(0.0f),
                              mesh.hasNormals() ? mesh.normal(t[2]) : Vector3f(0.0f),
                              rays[k].o,
                              rays[k].d};
        for (size_t q = 0; q < 8; ++q)
            for (int c = 0; c < 3; ++c) in[3 * q + size_t(c)][k] = v[q][c];
        in[H::kU][k] = hits[k].u, in[H::kV][k] = hits[k].v;
        in[H::kHasNormals][k] = mesh.hasNormals() ? 1.0f : 0.0f;
    }
    uint32_t bent = 0;
    const std::string names = testing::forEachSimdTarget([&](const char* target) {
        ASSERT_TRUE(fillHits(testing::bindLanes<H>(in, out, n, m))) << target;
        for (size_t k = 0; k < n; ++k) {
            Intersection its;
            accel.fill(rays[k], hits[k], its);
            const Frame& f = its.shFrame;
            const float scalar[H::kOuts] = {
                its.p.x,  its.p.y,  its.p.z,  its.pError.x, its.pError.y, its.pError.z,
                its.ng.x, its.ng.y, its.ng.z, f.s.x,        f.s.y,        f.s.z,
                f.t.x,    f.t.y,    f.t.z,    f.n.x,        f.n.y,        f.n.z};
            for (int q = 0; q < H::kOuts; ++q)
                ASSERT_EQ(bitsOf(out[size_t(q)][k]), bitsOf(scalar[q]))
                    << target << ", lane " << k << ", output " << q << ": " << out[size_t(q)][k]
                    << " against " << scalar[q];
            bent += its.mesh->hasNormals() && !(f.n == its.ng) && !(f.n == -its.ng);
        }
    });
    EXPECT_GT(bent, 0u) << "no lane had a shading normal of its own";
    std::printf("targets compared: %s\n", names.c_str());
}

}  // namespace
}  // namespace tessera
