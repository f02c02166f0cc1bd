// A job's units on their own: layout, the pending order, the lease and merge transitions
// and their counters, recovery and the refinement of target-error jobs.
#include "tessera/job/unit_book.h"

#include <gtest/gtest.h>

#include <limits>

#include "tessera/error.h"

namespace tessera::job {
namespace {

TEST(UnitId, IsPassMajor) {
    EXPECT_EQ(UnitId::of(0, 4), (UnitId{0, 0}));
    EXPECT_EQ(UnitId::of(5, 4), (UnitId{1, 1}));
    EXPECT_EQ(UnitId::of(11, 4), (UnitId{3, 2}));
    for (uint32_t u = 0; u < 40; ++u) EXPECT_EQ(UnitId::of(u, 7).index(7), u);
}

constexpr uint64_t kNoLimit = std::numeric_limits<uint64_t>::max();

// 3 x 2 tiles of 8 pixels (the last column 4 wide), 4 passes of 2 samples.
UnitLayout uniform() {
    UnitLayout l;
    l.width = 20;
    l.height = 16;
    l.tileSize = 8;
    l.spp = 8;
    l.passSpp = 2;
    return l;
}

UnitLayout adaptive(uint32_t minPasses) {
    UnitLayout l = uniform();
    l.spp = 16;
    l.passSpp = 1;
    l.adaptive = true;
    l.minPasses = minPasses;
    return l;
}

// Takes and merges every pending unit in the order handed out; returns that order.
std::vector<uint32_t> drain(UnitBook& b) {
    std::vector<uint32_t> order;
    while (b.hasPending()) {
        const uint32_t u = b.take();
        EXPECT_TRUE(b.beginMerge(u));
        b.finishMerge(u);
        order.push_back(u);
    }
    return order;
}

TEST(UnitBook, CutsTheImageIntoTilesTimesPassesNumberedPassMajor) {
    UnitBook b(uniform(), kNoLimit);
    EXPECT_EQ(b.tileCount(), 6u);
    EXPECT_EQ(b.passCount(), 4u);
    ASSERT_EQ(b.size(), 24u);
    EXPECT_EQ(b.id(7), (UnitId{1, 1}));
    EXPECT_EQ(b.index({5, 3}), 23u);
    EXPECT_EQ(b.tileOf(8).x0, 16);
    EXPECT_EQ(b.tileOf(8).x1, 20);  // the image's edge, not the tile size
    EXPECT_EQ(b.passOf(8).begin, 2u);
    EXPECT_EQ(b.passOf(8).end, 4u);
}

TEST(UnitBook, RefusesALayoutBeyondTheUnitLimitBeforeAllocating) {
    UnitLayout l = uniform();
    EXPECT_THROW(UnitBook(l, 23), Error);  // 24 units
    EXPECT_NO_THROW(UnitBook(l, 24));
    l.tileSize = 1;
    l.width = l.height = 1 << 20;
    EXPECT_THROW(UnitBook(l, 4'000'000), Error);  // 2^40 tiles
    l.tileSize = 0;
    EXPECT_THROW(UnitBook(l, kNoLimit), Error);
}

TEST(UnitBook, AUniformJobGoesOutInIndexOrderAndCompletesPassesInOrder) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    EXPECT_EQ(b.pendingCount(), 24u);
    const std::vector<uint32_t> order = drain(b);
    for (uint32_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], i);
    EXPECT_EQ(b.done(), 24u);
    EXPECT_EQ(b.passesDone(), 4u);
    EXPECT_EQ(b.sppReached(), 8u);
    EXPECT_TRUE(b.drained());
}

TEST(UnitBook, APassCompletesOnlyOnceEveryTileOfItAndOfThoseBeforeIsMerged) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    std::vector<uint32_t> out;
    for (int i = 0; i < 12; ++i) out.push_back(b.take());  // passes 0 and 1
    EXPECT_EQ(b.leased(), 12u);
    // Pass 1 first, then pass 0 but its last tile.
    for (uint32_t u = 6; u < 12; ++u) {
        ASSERT_TRUE(b.beginMerge(u));
        EXPECT_FALSE(b.finishMerge(u));
    }
    for (uint32_t u = 0; u < 5; ++u) {
        ASSERT_TRUE(b.beginMerge(u));
        EXPECT_FALSE(b.finishMerge(u));
    }
    EXPECT_EQ(b.passesDone(), 0u);
    EXPECT_EQ(b.sppReached(), 0u);
    ASSERT_TRUE(b.beginMerge(5));
    EXPECT_TRUE(b.finishMerge(5));  // both passes complete with it
    EXPECT_EQ(b.passesDone(), 2u);
    EXPECT_EQ(b.sppReached(), 4u);
    EXPECT_EQ(b.leased(), 0u);
    EXPECT_EQ(b.tileSpp(3), 4u);
}

TEST(UnitBook, AUnitGivenBackGoesOutAgainBeforeLaterUnits) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    const uint32_t first = b.take(), second = b.take();
    EXPECT_TRUE(b.giveBack(first));
    EXPECT_FALSE(b.giveBack(first));  // no longer leased
    EXPECT_EQ(b.leased(), 1u);
    EXPECT_EQ(b.take(), first);
    EXPECT_NE(b.take(), second);
}

TEST(UnitBook, ADuplicateResultIsNotMergedTwice) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    const uint32_t u = b.take();
    ASSERT_TRUE(b.beginMerge(u));
    EXPECT_FALSE(b.beginMerge(u));  // being merged
    b.finishMerge(u);
    EXPECT_FALSE(b.beginMerge(u));  // merged
    EXPECT_EQ(b.done(), 1u);
}

TEST(UnitBook, AResultThatCannotBeRecordedGoesBackToTheQueue) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    const uint32_t u = b.take();
    ASSERT_TRUE(b.beginMerge(u));
    b.abortMerge(u, /*requeue=*/true);
    EXPECT_EQ(b[u].state, UnitState::Pending);
    EXPECT_EQ(b.take(), u);
    ASSERT_TRUE(b.beginMerge(u));
    b.abortMerge(u, /*requeue=*/false);
    EXPECT_EQ(b[u].state, UnitState::Pending);
    EXPECT_EQ(b.pendingCount(), 23u);  // not queued again
}

TEST(UnitBook, AFailureCountsAnAttemptAndTheCallerDecidesWhatFollows) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    const uint32_t u = b.take();
    EXPECT_EQ(b.fail(u), 1);
    EXPECT_EQ(b.leased(), 0u);
    EXPECT_EQ(b.pendingCount(), 23u);
    b.queue(u, b[u].key);
    EXPECT_EQ(b.take(), u);
    EXPECT_EQ(b.fail(u), 2);
    EXPECT_EQ(b.attempted(), std::vector<uint32_t>{u});
    // stopAll: what a failed or cancelled job does.
    b.take();
    b.stopAll();
    EXPECT_FALSE(b.hasPending());
    EXPECT_EQ(b.leased(), 0u);
    EXPECT_TRUE(b.drained());
}

TEST(UnitBook, RestartForgetsProgressAndAttempts) {
    UnitBook b(uniform(), kNoLimit);
    b.scheduleInitial();
    drain(b);
    b.restart();
    EXPECT_EQ(b.done(), 0u);
    EXPECT_EQ(b.passesDone(), 0u);
    EXPECT_EQ(b.pendingCount(), 24u);
    EXPECT_TRUE(b.attempted().empty());
}

TEST(UnitBook, RecoveryRebuildsCountersAndQueuesWhatIsNotMerged) {
    UnitBook b(uniform(), kNoLimit);
    for (uint32_t u : {0u, 1u, 2u, 3u, 4u, 5u, 9u}) b.markMerged(u);
    b.setAttempts(7, 2);
    b.rebuildAfterRecovery();
    EXPECT_EQ(b.done(), 7u);
    EXPECT_EQ(b.passesDone(), 1u);
    EXPECT_EQ(b.pendingCount(), 17u);
    EXPECT_EQ(b[7].attempts, 2);
    EXPECT_EQ(b.take(), 6u);
    const std::vector<uint32_t> rest = drain(b);
    EXPECT_EQ(std::count(rest.begin(), rest.end(), 9u), 0);
    EXPECT_EQ(b.done(), 23u);  // unit 6 is still out
}

TEST(UnitBook, ATargetErrorJobStartsWithItsMinimumPassesPerTile) {
    UnitBook b(adaptive(3), kNoLimit);
    EXPECT_EQ(b.minPasses(), 3u);
    b.scheduleInitial();
    EXPECT_EQ(b.pendingCount(), 3u * 6u);
    EXPECT_TRUE(b.scheduled(b.index({4, 2})));
    EXPECT_FALSE(b.scheduled(b.index({4, 3})));
    // The minimum is at least two (an estimate needs two passes), four by default.
    EXPECT_EQ(UnitBook(adaptive(1), kNoLimit).minPasses(), 2u);
    EXPECT_EQ(UnitBook(adaptive(0), kNoLimit).minPasses(), 4u);
}

TEST(UnitBook, RefinementQueuesMorePassesOfTheTileAboveItsTargetFirst) {
    UnitBook b(adaptive(2), kNoLimit);
    b.scheduleInitial();
    // Before every tile has its minimum there is no plan.
    b.take();
    EXPECT_FALSE(b.refine(1e-3).ready);
    b.stopAll();
    b.restart();
    drain(b);
    for (uint32_t t = 0; t < b.tileCount(); ++t) b.setTileError(t, t == 4 ? 1e-1 : 1e-6, true);
    const Refinement plan = b.refine(1e-3);
    ASSERT_TRUE(plan.ready);
    ASSERT_EQ(plan.more.size(), 1u);
    EXPECT_EQ(plan.more[0].tile, 4u);
    ASSERT_TRUE(b.hasPending());
    const uint32_t next = b.take();
    EXPECT_EQ(b.id(next), (UnitId{4, 2}));
    EXPECT_TRUE(b.scheduled(next));
    EXPECT_EQ(b.sppMin(), 2u);
    ASSERT_TRUE(b.beginMerge(next));
    b.finishMerge(next);
    EXPECT_EQ(b.sppMax(), 3u);
    EXPECT_EQ(b.sppMin(), 2u);
}

TEST(UnitBook, RecoveryOfATargetErrorJobGivesBackThePassesBelowTheHighestMerged) {
    UnitBook b(adaptive(2), kNoLimit);
    // Tile 1 had passes 0, 1 and 3 merged (pass 2 was in flight at the crash).
    for (uint32_t p : {0u, 1u, 3u}) b.markMerged(b.index({1, p}));
    b.rebuildAfterRecovery();
    EXPECT_TRUE(b.scheduled(b.index({1, 3})));
    EXPECT_FALSE(b.scheduled(b.index({1, 4})));
    EXPECT_FALSE(b.scheduled(b.index({0, 2})));
    // Every other tile's two passes, and tile 1's pass 2.
    EXPECT_EQ(b.pendingCount(), 5u * 2u + 1u);
    EXPECT_EQ(b.done(), 3u);
}

}  // namespace
}  // namespace tessera::job
