// A local render drives the job model: its units, their order and, for a target-error render,
// the farm's refinement rule (tessera/job/refinement.h), which exists once.
#include "tessera/render/render/job_render.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <vector>

#include "project_scene.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/adaptive.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

// Test-only integrator: fails every sample of the pixels right of x = 20, so that some
// units render and one thread's failure meets the others at work.
class FailingIntegrator final : public Integrator {
public:
    explicit FailingIntegrator(const PropertyList&) {}
    Color3f Li(const Scene&, Sampler&, const Ray3f& ray) const override {
        if (ray.d.x > 0.1f) throw std::runtime_error("this integrator fails");
        return Color3f(1.0f);
    }
    IntegratorNeeds needs() const override { return {.bsdfs = false, .emitters = false}; }
};
TESSERA_REGISTER_CLASS(FailingIntegrator, "job_render_test_fails");

namespace {

std::shared_ptr<Scene> diffuseBox(const std::string& integrator, int side) {
    return testscenes::projectScene("cbox-diffuse.xml", integrator, side);
}

JobRenderOptions uniform(uint64_t spp, uint64_t passSpp, int threads) {
    JobRenderOptions o;
    o.layout.tileSize = 16;
    o.layout.spp = spp;
    o.layout.passSpp = passSpp;
    o.seed = 3;
    o.threads = threads;
    return o;
}

TEST(JobRender, UniformPassesComeWholeAndInOrder) {
    auto scene = diffuseBox("direct_mis", 48);
    JobRenderOptions o = uniform(12, 2, 2);
    std::vector<size_t> passes;
    std::vector<uint64_t> samples;
    o.onPass = [&](size_t pass, const job::JobImage& est, double) {
        passes.push_back(pass);
        samples.push_back(est.accumulator().totalSamples());
    };
    JobRenderResult r = renderJob(*scene, o);
    ASSERT_EQ(passes, (std::vector<size_t>{0, 1, 2, 3, 4, 5}));
    for (size_t p = 0; p < passes.size(); ++p) EXPECT_EQ(samples[p], (p + 1) * 2 * 48 * 48);
    EXPECT_FALSE(r.interrupted);
    EXPECT_EQ(r.book.done(), r.book.size());
    EXPECT_EQ(r.book.sppReached(), 12u);
}

TEST(JobRender, UniformImageDoesNotDependOnThreads) {
    auto scene = diffuseBox("path_mis", 40);
    JobRenderResult one = renderJob(*scene, uniform(8, 1, 1));
    JobRenderResult three = renderJob(*scene, uniform(8, 1, 3));
    // Passes merge whole, each in tile order: the same sums to the last bit.
    EXPECT_EQ(one.image.accumulator().sums(), three.image.accumulator().sums());
    EXPECT_EQ(one.image.accumulator().counts(), three.image.accumulator().counts());
}

TEST(JobRender, AStoppedUniformRenderKeepsItsFinishedPassesOnly) {
    auto scene = diffuseBox("direct_mis", 32);
    std::atomic<bool> stop{false};
    JobRenderOptions o = uniform(64, 4, 2);
    o.stop = &stop;
    o.onPass = [&](size_t pass, const job::JobImage&, double) {
        if (pass == 2) stop = true;
    };
    JobRenderResult r = renderJob(*scene, o);
    EXPECT_TRUE(r.interrupted);
    const uint64_t spp = r.book.sppReached();
    EXPECT_GE(spp, 12u);
    EXPECT_LT(spp, 64u);
    for (uint32_t c : r.image.accumulator().counts()) EXPECT_EQ(c, spp);
}

// The local target-error render stops where the shared rule says: the book it drove has
// nothing pending and nothing out, the rule over its final state asks for no more passes,
// the tiles' samples are what the book merged, and the tiles were refined unequally.
TEST(JobRender, TargetErrorRenderEndsWhereTheJobModelsRuleDoes) {
    auto scene = diffuseBox("direct_mis", 64);
    JobRenderOptions o;
    o.layout.tileSize = 16;
    o.layout.spp = 256;
    o.layout.passSpp = 2;
    o.layout.adaptive = true;
    o.targetError = 3e-3;
    o.seed = 7;
    o.threads = 2;
    JobRenderResult r = renderJob(*scene, o);
    job::UnitBook& book = r.book;
    EXPECT_TRUE(book.drained());
    ASSERT_TRUE(r.plan.ready);
    const job::Refinement again = book.refine(o.targetError);
    EXPECT_TRUE(again.ready);
    EXPECT_TRUE(again.more.empty()) << again.more.size() << " tiles would get more passes";
    EXPECT_EQ(book.pendingCount(), 0u);
    for (uint32_t t = 0; t < book.tileCount(); ++t) {
        const Rect& tile = book.tiles()[t];
        EXPECT_EQ(r.image.accumulator().counts()[size_t(tile.y0) * 64 + size_t(tile.x0)],
                  book.tileSpp(t))
            << "tile " << t;
    }
    EXPECT_LT(book.sppMin(), book.sppMax());
    EXPECT_LE(book.sppMax(), 256u);
}

// renderAdaptive is that render: the same book, so the same samples per tile.
TEST(JobRender, RenderAdaptiveIsATargetErrorJob) {
    auto scene = diffuseBox("direct_mis", 32);
    AdaptiveRenderOptions a;
    a.targetError = 5e-3;
    a.maxSpp = 128;
    a.passSpp = 2;
    a.tileSize = 16;
    a.seed = 7;
    a.threads = 1;
    AdaptiveRenderResult ar = renderAdaptive(*scene, a);
    JobRenderOptions o;
    o.layout.tileSize = 16;
    o.layout.spp = 128;
    o.layout.passSpp = 2;
    o.layout.adaptive = true;
    o.layout.minPasses = 4;
    o.targetError = 5e-3;
    o.seed = 7;
    o.threads = 1;
    JobRenderResult r = renderJob(*scene, o);
    EXPECT_EQ(ar.image.accumulator().counts(), r.image.accumulator().counts());
    EXPECT_EQ(ar.sppMax, r.book.sppMax());
}

// A render thread's failure ends the render with that error, on every thread count: the
// units it left taken would otherwise keep the other threads waiting for a pass to complete.
TEST(JobRender, AFailingUnitEndsTheRenderWithItsError) {
    for (int threads : {1, 3}) {
        auto scene = diffuseBox("job_render_test_fails", 48);
        JobRenderOptions o = uniform(8, 1, threads);
        EXPECT_THROW(
            {
                try {
                    renderJob(*scene, o);
                } catch (const std::runtime_error& e) {
                    EXPECT_STREQ(e.what(), "this integrator fails");
                    throw;
                }
            },
            std::runtime_error)
            << threads << " threads";
    }
}

}  // namespace
}  // namespace tessera
