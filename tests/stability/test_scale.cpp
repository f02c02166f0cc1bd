// Case 1 of the suite (docs/stability.md): the same Cornell-like box at scales 1e-4 ... 1e4 and
// translated by 1e4 must render like the box at scale 1 (block z-test of two independent renders,
// see compareRenders), with no invalid sample. Acne or light leaks at a scale would show up as a
// systematic darkening or brightening of some block.
#include <gtest/gtest.h>

#include "harness.h"
#include "scenes.h"
#include "tessera/render/scene/scene.h"

namespace stab {
namespace {

struct ScaleCase {
    const char* name;
    float scale;
    Vector3f t;
};

void runScaleCases(const std::string& integrator, int spp, const char* tag) {
    BoxOptions ref;
    ref.integrator = integratorXml(integrator);
    ref.spp = spp;
    auto refScene = loadGenerated(std::string("scale_ref_") + tag,
                                  cornellBox(std::string("scale_ref_") + tag, ref));
    RenderResult a = render(*refScene, 1);
    EXPECT_EQ(a.invalid, 0u);
    uint64_t seed = 2;
    for (ScaleCase c :
         {ScaleCase{"scale 1e-4", 1e-4f, {0, 0, 0}}, ScaleCase{"scale 1e-2", 1e-2f, {0, 0, 0}},
          ScaleCase{"scale 1e2", 1e2f, {0, 0, 0}}, ScaleCase{"scale 1e4", 1e4f, {0, 0, 0}},
          ScaleCase{"translated 1e4", 1, {1e4f, 1e4f, 1e4f}}}) {
        BoxOptions o = ref;
        o.scale = c.scale;
        o.translate = c.t;
        std::string name = fmt::format("scale_{}_{}", seed, tag);
        auto scene = loadGenerated(name, cornellBox(name, o));
        RenderResult b = render(*scene, seed++);
        Comparison cmp = compareRenders(a.img, b.img);
        Row r;
        r.caseId = fmt::format("1 cbox {} ({})", c.name, integrator);
        r.expected = fmt::format("mean {:.4f} (scale 1)", cmp.meanA);
        r.measured = fmt::format("mean {:.4f}, max|z| {:.2f}", cmp.meanB, cmp.maxAbsZ);
        r.tolerance = fmt::format("|z| <= {:.2f} (16 blocks)", cmp.zCrit);
        r.invalid = a.invalid + b.invalid;
        r.pass = cmp.pass && r.invalid == 0;
        record(r);
        EXPECT_TRUE(cmp.pass) << c.name << ": max |z| " << cmp.maxAbsZ;
        EXPECT_EQ(b.invalid, 0u) << c.name;
    }
}

TEST(Scale, CornellBoxScales) { runScaleCases("direct_mis", 256, "dmis"); }
// Indirect light too: every bounce spawns rays from hit points at the scale in question.
TEST(Scale, CornellBoxScalesPathMIS) { runScaleCases("path_mis", 256, "pmis"); }
// The guide's tree spans the scene's bounds and trains on paths at the scale in question.
TEST(Scale, CornellBoxScalesPathGuided) { runScaleCases("path_guided", 256, "pguided"); }

}  // namespace
}  // namespace stab
