// The target-error rule of the job model on its own: which tiles get how many more passes.
#include "tessera/job/refinement.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tessera::job {
namespace {

struct Adaptive {
    std::vector<Rect> tiles{{0, 0, 8, 8}, {8, 0, 16, 8}};
    std::vector<SampleRange> passes = makePasses(16, 1);
    std::vector<uint32_t> merged{4, 4}, scheduled{4, 4};
    std::vector<double> error{1e-2, 1e-5};
    std::vector<uint8_t> reliable{1, 1};
    Refinement plan(double target, uint32_t minPasses = 4) {
        return planRefinement(
            {tiles, passes, merged, scheduled, error, reliable, minPasses, target});
    }
};

TEST(Refinement, WaitsForEveryTilesMinimum) {
    Adaptive a;
    a.merged = {4, 3};
    EXPECT_FALSE(a.plan(1e-3).ready);
}

TEST(Refinement, GivesPassesToTheTileAboveItsTarget) {
    Adaptive a;
    Refinement r = a.plan(1e-3);
    ASSERT_TRUE(r.ready);
    EXPECT_NEAR(r.imageError, (1e-2 + 1e-5) / 2, 1e-12);  // equal areas
    ASSERT_EQ(r.more.size(), 1u);
    EXPECT_EQ(r.more[0].tile, 0u);
    // At most as many passes as it has, and no more than the job has left.
    EXPECT_GE(r.more[0].passes, 1u);
    EXPECT_LE(r.more[0].passes, 4u);
    EXPECT_LT(r.more[0].key, -1.0);  // worse than its target: ahead in the queue
}

TEST(Refinement, AnUnreliableEstimateBelowItsTargetGetsOneMorePass) {
    Adaptive a;
    a.error = {1e-6, 1e-6};
    a.reliable = {1, 0};
    Refinement r = a.plan(1e-3);
    ASSERT_EQ(r.more.size(), 1u);
    EXPECT_EQ(r.more[0].tile, 1u);
    EXPECT_EQ(r.more[0].passes, 1u);
    EXPECT_DOUBLE_EQ(r.more[0].key, -1.0);
}

TEST(Refinement, TilesWithPassesInFlightOrAtTheCapGetNone) {
    Adaptive a;
    a.scheduled = {5, 4};  // tile 0 still has a pass out
    a.merged = {4, 16};
    a.scheduled[1] = 16;  // tile 1 has every pass
    a.error = {1e-2, 1e-2};
    EXPECT_TRUE(a.plan(1e-3).more.empty());
}

// A tile without an estimate yet (fewer than 2 independent groups, e.g. a sobol replicate
// spread over its first passes) gets as many passes again; the others aim at the image's
// target, and the image has no error yet.
TEST(Refinement, ATileWithoutAnEstimateGetsAsManyPassesAgain) {
    Adaptive a;
    a.error = {INFINITY, 1e-2};
    a.reliable = {0, 1};
    Refinement r = a.plan(1e-3);
    ASSERT_TRUE(r.ready);
    EXPECT_EQ(r.imageError, -1.0);
    ASSERT_EQ(r.more.size(), 2u);
    EXPECT_EQ(r.more[0].tile, 0u);
    EXPECT_EQ(r.more[0].passes, 4u);
    EXPECT_EQ(r.more[1].tile, 1u);
    EXPECT_EQ(r.more[1].passes, 4u);  // 10x its target E: as many as it has, at most
    a.error = {NAN, 1e-6};
    r = a.plan(1e-3);
    ASSERT_EQ(r.more.size(), 1u);  // the estimated tile is below E
    EXPECT_EQ(r.more[0].passes, 4u);
}

}  // namespace
}  // namespace tessera::job
