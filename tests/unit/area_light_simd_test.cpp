// Light sampling over SIMD lanes (sampleAreaLights, emitters/area_light_table.h) gives each
// lane exactly what Scene::sampleEmitter and Emitter::sample give it one at a time, on every
// Highway target this build compiles that the CPU running the test supports; and scenes whose
// lights it cannot sample that way get no table.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "tessera/render/emitters/area_light_table.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

uint32_t bitsOf(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
}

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

// Lanes of points and numbers: random ones, and numbers on every CDF entry of the table
// (ties of std::upper_bound), at 0 and just below 1.
struct Inputs {
    std::vector<float> refX, refY, refZ, uSelect, u0, u1;
    uint32_t n = 0;
    void add(Point3f p, float s, float a, float b) {
        refX.push_back(p.x), refY.push_back(p.y), refZ.push_back(p.z);
        uSelect.push_back(s), u0.push_back(a), u1.push_back(b);
        ++n;
    }
    void pad() {
        while (refX.size() % kAreaLightPad) add({0, 0, 0}, 0, 0, 0), --n;
    }
};

Inputs inputsFor(const AreaLightTable& t) {
    Inputs in;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> unit(0.0f, 0x1.fffffep-1f), pos(-2.5f, 2.5f);
    for (int k = 0; k < 3000; ++k)
        in.add({pos(rng), pos(rng) + 1, pos(rng)}, unit(rng), unit(rng), unit(rng));
    const float edges[] = {0.0f, 0x1.fffffep-1f, 0.5f};
    for (float c : t.cdf)
        for (float s : edges) in.add({0.1f, 0.2f, 0.3f}, s, c, 0.25f);
    for (float s : edges)
        for (float a : edges) in.add({0.1f, 1.9f, 0.3f}, s, a, a);  // on the quad's plane
    in.pad();
    return in;
}

// Every lane of the kernel against the scalar emitter sample of the same numbers.
void compareLanes(const Scene& scene, const Inputs& in, const std::string& target) {
    const AreaLightTable& t = *scene.areaLights();
    const size_t m = in.refX.size();
    std::vector<std::vector<float>> out(14, std::vector<float>(m));
    std::vector<int32_t> ok(m);
    AreaLightLanes l;
    l.n = in.n;
    l.refX = in.refX.data(), l.refY = in.refY.data(), l.refZ = in.refZ.data();
    l.uSelect = in.uSelect.data(), l.u0 = in.u0.data(), l.u1 = in.u1.data();
    float** outs[] = {&l.pX,  &l.pY,  &l.pZ,   &l.nX,  &l.nY,  &l.nZ,  &l.wiX,
                      &l.wiY, &l.wiZ, &l.dist, &l.pdf, &l.leR, &l.leG, &l.leB};
    for (int k = 0; k < 14; ++k) *outs[k] = out[k].data();
    l.ok = ok.data();
    ASSERT_TRUE(sampleAreaLights(t, l)) << target;
    uint32_t carried = 0;
    for (uint32_t k = 0; k < in.n; ++k) {
        float u = in.uSelect[k], pSel = 0;
        const Emitter* e = scene.sampleEmitter(u, pSel);
        EmitterQueryRecord rec(Point3f(in.refX[k], in.refY[k], in.refZ[k]));
        const Color3f Le = e->sample(rec, Point2f(in.u0[k], in.u1[k]));
        ASSERT_EQ(ok[k] != 0, !Le.isZero()) << target << ", lane " << k;
        if (!ok[k]) continue;
        ++carried;
        const float scalar[14] = {rec.p.x,  rec.p.y,  rec.p.z,  rec.n.x, rec.n.y, rec.n.z, rec.wi.x,
                                  rec.wi.y, rec.wi.z, rec.dist, rec.pdf, Le.r,    Le.g,    Le.b};
        for (int q = 0; q < 14; ++q)
            ASSERT_EQ(bitsOf(out[q][k]), bitsOf(scalar[q]))
                << target << ", lane " << k << ", quantity " << q << ": " << out[q][k]
                << " against " << scalar[q];
    }
    // Both outcomes occur: the comparison covers samples that carry light and ones that do not.
    EXPECT_GT(carried, in.n / 4) << target;
    EXPECT_LT(carried, in.n) << target;
}

TEST(AreaLightSimd, LanesEqualScalarSamplingOnEveryTarget) {
    testing::ScratchDir dir;
    auto scene = sceneWith(dir, light("quad.obj", "10 10 10") + light("strip.obj", "1 0 2"));
    ASSERT_NE(scene->areaLights(), nullptr);
    const Inputs in = inputsFor(*scene->areaLights());
    std::string names;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        hwy::SetSupportedTargetsForTest(target);
        if (target == HWY_SCALAR) {
            // No SIMD: the kernel declines and the caller samples one lane at a time.
            AreaLightLanes l;
            l.n = 1;
            EXPECT_FALSE(sampleAreaLights(*scene->areaLights(), l));
            continue;
        }
        names += std::string(names.empty() ? "" : ", ") + hwy::TargetName(target);
        compareLanes(*scene, in, hwy::TargetName(target));
        if (HasFatalFailure()) break;
    }
    hwy::SetSupportedTargetsForTest(0);
    RecordProperty("targets", names);
    std::printf("targets compared: %s\n", names.c_str());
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
    // An integrator that samples no light builds none.
    EXPECT_EQ(sceneWith(dir, light("quad.obj", "1 1 1"), "normals")->areaLights(), nullptr);
    EXPECT_NE(sceneWith(dir, light("quad.obj", "1 1 1"))->areaLights(), nullptr);
}

}  // namespace
}  // namespace tessera
