// Light sampling over SIMD lanes (sampleAreaLights, emitters/area_light_table.h) gives each
// lane exactly what Scene::sampleEmitter and Emitter::sample give it one at a time, on every
// Highway target this build compiles that the CPU running the test supports; and scenes whose
// lights it cannot sample that way get no table.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "tessera/render/emitters/area_light_table.h"
#include "tessera/render/integrators/lighting.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::bitsOf;

// A floor and the lights `lights` (mesh elements), from the OBJ files the test writes.
std::shared_ptr<Scene> sceneWith(const testing::ScratchDir& dir, const std::string& lights,
                                 const std::string& integrator = "path_mis") {
    dir.write("floor.obj", "v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nf 1 2 3 4\n");
    // Vertex normals against the winding: the light shines down, away from its winding.
    dir.write("quad.obj",
              "v -0.5 1.9 -0.5\nv 0.5 1.9 -0.5\nv 0.5 1.9 0.5\nv -0.5 1.9 0.5\n"
              "vn 0 -1 0\nf 1//1 2//1 3//1 4//1\n");
    // Triangles of very different areas, one of them degenerate (zero weight in the CDF).
    dir.write("strip.obj",
              "v 1 0.5 1\nv 1.2 0.5 1\nv 1 0.9 1\nv 1.0001 0.5 1\nv 1 0.5001 1\n"
              "v 1 0.5 1.3\nv 1.3 0.5 1.3\nv 1 1.5 1.3\n"
              "f 1 2 3\nf 1 1 2\nf 1 4 5\nf 6 7 8\n");
    // Vertex normals on both sides of the triangle: the emitting side depends on the point.
    dir.write("mixed.obj",
              "v 0 1 0\nv 1 1 0\nv 0 1 1\nvn 0 1 0\nvn 0 -1 0\n"
              "f 1//1 2//2 3//1\n");
    std::string xml = "<scene><integrator type=\"" + integrator +
                      "\"/>"
                      "<camera type=\"perspective\"><integer name=\"width\" value=\"8\"/>"
                      "<integer name=\"height\" value=\"8\"/></camera>"
                      "<mesh type=\"obj\"><string name=\"filename\" value=\"floor.obj\"/></mesh>" +
                      lights + "</scene>";
    return std::static_pointer_cast<Scene>(loadSceneString(xml, "lights.xml", dir.path()));
}

std::string light(const std::string& obj, const std::string& radiance) {
    return "<mesh type=\"obj\"><string name=\"filename\" value=\"" + obj +
           "\"/><emitter type=\"area\"><color name=\"radiance\" value=\"" + radiance +
           "\"/></emitter></mesh>";
}

// Lanes of hit records and numbers: hits of random rays in the scene with random numbers, and
// numbers on every CDF entry of the table (ties of std::upper_bound), at 0 and just below 1.
struct Inputs {
    using L = AreaLightLanes;
    std::vector<Intersection> its;
    std::vector<std::vector<float>> in = std::vector<std::vector<float>>(L::kIns);

    void add(const Intersection& h, float s, float a, float b) {
        its.push_back(h);
        const Vector3f v[] = {h.p, h.pError, h.ng, h.wi, h.shFrame.s, h.shFrame.t, h.shFrame.n};
        for (int k = 0; k < 7; ++k)
            for (int c = 0; c < 3; ++c) in[3 * k + c].push_back(v[k][c]);
        in[L::kUSelect].push_back(s), in[L::kU0].push_back(a), in[L::kU1].push_back(b);
    }
    uint32_t size() const { return uint32_t(its.size()); }
    size_t padded() const {
        return (its.size() + kAreaLightPad - 1) / kAreaLightPad * kAreaLightPad;
    }
};

Inputs inputsFor(const Scene& scene) {
    Inputs in;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> unit(0.0f, 0x1.fffffep-1f), pos(-1.9f, 1.9f),
        dir(-1.0f, 1.0f);
    std::vector<Intersection> hits;
    while (hits.size() < 600) {
        Vector3f d(dir(rng), dir(rng), dir(rng));
        if (!(squaredNorm(d) > 0.01f)) continue;
        Intersection its;
        if (scene.rayIntersect(Ray3f(Point3f(pos(rng), pos(rng) / 2 + 1, pos(rng)), normalize(d)),
                               its))
            hits.push_back(its);
    }
    for (int k = 0; k < 3000; ++k)
        in.add(hits[size_t(k) % hits.size()], unit(rng), unit(rng), unit(rng));
    const float edges[] = {0.0f, 0x1.fffffep-1f, 0.5f};
    for (float c : scene.areaLights()->cdf)
        for (float s : edges) in.add(hits[0], s, c, 0.25f);
    for (float s : edges)
        for (float a : edges) in.add(hits[1], s, a, a);
    return in;
}

// Every lane of the kernel against lighting.h's sampleLight and shadowRay with the same
// numbers.
void compareLanes(const Scene& scene, const Inputs& in, const std::string& target) {
    using L = AreaLightLanes;
    const size_t m = in.padded();
    std::vector<std::vector<float>> ins = in.in, outs(L::kOuts, std::vector<float>(m));
    for (auto& v : ins) v.resize(m, 0.0f);
    std::vector<int32_t> ok(m);
    L l;
    l.n = in.size();
    for (int k = 0; k < L::kIns; ++k) l.in[k] = ins[size_t(k)].data();
    for (int k = 0; k < L::kOuts; ++k) l.out[k] = outs[size_t(k)].data();
    l.ok = ok.data();
    ASSERT_TRUE(sampleAreaLights(*scene.areaLights(), l)) << target;
    uint32_t carried = 0;
    for (uint32_t k = 0; k < in.size(); ++k) {
        const Intersection& its = in.its[k];
        LightQuery q;
        BSDFQueryRecord b;
        const bool sampled = sampleLight(scene, its, Vector3f(0, 0, 1), in.in[L::kUSelect][k],
                                         Point2f(in.in[L::kU0][k], in.in[L::kU1][k]), q, b);
        ASSERT_EQ(ok[k] != 0, sampled) << target << ", lane " << k;
        if (!sampled) continue;
        ++carried;
        const Ray3f shadow = shadowRay(its, q.rec, q.delta);
        const EmitterQueryRecord& r = q.rec;
        const float scalar[L::kOuts] = {r.p.x,      r.p.y,      r.p.z,      r.n.x,      r.n.y,
                                        r.n.z,      r.wi.x,     r.wi.y,     r.wi.z,     r.dist,
                                        r.pdf,      q.Le.r,     q.Le.g,     q.Le.b,     b.wo.x,
                                        b.wo.y,     b.wo.z,     shadow.o.x, shadow.o.y, shadow.o.z,
                                        shadow.d.x, shadow.d.y, shadow.d.z, shadow.maxt};
        EXPECT_EQ(shadow.mint, 0.0f);
        for (int o = 0; o < L::kOuts; ++o)
            ASSERT_EQ(bitsOf(outs[size_t(o)][k]), bitsOf(scalar[o]))
                << target << ", lane " << k << ", output " << o << ": " << outs[size_t(o)][k]
                << " against " << scalar[o];
    }
    // Both outcomes occur: the comparison covers samples that carry light and ones that do not.
    EXPECT_GT(carried, in.size() / 8) << target;
    EXPECT_LT(carried, in.size()) << target;
}

void compareOnEveryTarget(const Scene& scene) {
    const Inputs in = inputsFor(scene);
    std::string names;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        hwy::SetSupportedTargetsForTest(target);
        if (target == HWY_SCALAR) {
            // No SIMD: the kernel declines and the caller samples one lane at a time.
            AreaLightLanes l;
            l.n = 1;
            EXPECT_FALSE(sampleAreaLights(*scene.areaLights(), l));
            continue;
        }
        names += std::string(names.empty() ? "" : ", ") + hwy::TargetName(target);
        compareLanes(scene, in, hwy::TargetName(target));
        if (::testing::Test::HasFatalFailure()) break;
    }
    hwy::SetSupportedTargetsForTest(0);
    ::testing::Test::RecordProperty("targets", names);
    std::printf("targets compared: %s\n", names.c_str());
}

// A fan of 40 triangles of growing area over the floor, facing down.
std::string fanObj() {
    std::string obj = "v 0 1.5 0\n";
    for (int k = 0; k <= 40; ++k) {
        const double a = 0.15 * k;
        obj += "v " + std::to_string((1 + 0.05 * k) * std::cos(a)) + " 1.5 " +
               std::to_string((1 + 0.05 * k) * std::sin(a)) + "\n";
    }
    for (int k = 0; k < 40; ++k)
        obj += "f 1 " + std::to_string(k + 2) + " " + std::to_string(k + 3) + "\n";
    return obj;
}

// Two emitters, one alone (the kernel then broadcasts its entries instead of gathering), each
// of few triangles (tables that fit in a vector of the widest targets, read by permutation),
// and lights of more triangles than any vector holds (read by gathers).
TEST(AreaLightSimd, LanesEqualScalarSamplingOnEveryTarget) {
    for (int c = 0; c < 4; ++c) {
        const bool one = c % 2 == 1, big = c >= 2;
        testing::ScratchDir dir;
        dir.write("fan.obj", fanObj());
        const std::string first = big ? "fan.obj" : "quad.obj", second = "strip.obj";
        auto scene = sceneWith(dir, one ? light(big ? first : second, "1 0 2")
                                        : light(first, "10 10 10") + light(second, "1 0 2"));
        ASSERT_NE(scene->areaLights(), nullptr);
        ASSERT_EQ(scene->areaLights()->emitterCount(), one ? 1u : 2u);
        ASSERT_EQ(scene->areaLights()->p0x.size() > 16, big);
        compareOnEveryTarget(*scene);
        if (HasFatalFailure()) return;
    }
}

TEST(AreaLightSimd, NoTableWhereLightsDoNotQualify) {
    testing::ScratchDir dir;
    // A light whose emitting side depends on the point, and a point light.
    EXPECT_EQ(
        sceneWith(dir, light("quad.obj", "1 1 1") + light("mixed.obj", "1 1 1"))->areaLights(),
        nullptr);
    EXPECT_EQ(sceneWith(dir, light("quad.obj", "1 1 1") +
                                 "<emitter type=\"point\"><color name=\"power\" value=\"1 1 1\"/>"
                                 "<point name=\"position\" value=\"0 1 0\"/></emitter>")
                  ->areaLights(),
              nullptr);
    // An integrator that samples no light builds none, nor one the wavefront core does not run
    // (direct runs on the scalar loop); path_guided's image runs on the wavefront core.
    EXPECT_EQ(sceneWith(dir, light("quad.obj", "1 1 1"), "normals")->areaLights(), nullptr);
    EXPECT_EQ(sceneWith(dir, light("quad.obj", "1 1 1"), "direct")->areaLights(), nullptr);
    EXPECT_NE(sceneWith(dir, light("quad.obj", "1 1 1"), "path_guided")->areaLights(), nullptr);
    EXPECT_NE(sceneWith(dir, light("quad.obj", "1 1 1"))->areaLights(), nullptr);
}

}  // namespace
}  // namespace tessera
