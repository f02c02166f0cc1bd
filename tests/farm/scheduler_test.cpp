// The scheduler's decisions on their own, without a coordinator.
#include "scheduler.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tessera::coord {
namespace {

TEST(Scheduler, PriorityThenFewerUnitsServedThenOlder) {
    EXPECT_TRUE(ranksBefore({5, 100, 9}, {0, 0, 1}));  // priority wins over fairness
    EXPECT_FALSE(ranksBefore({0, 0, 1}, {5, 100, 9}));
    EXPECT_TRUE(ranksBefore({1, 3, 9}, {1, 4, 1}));  // equal priorities share
    EXPECT_TRUE(ranksBefore({1, 4, 1}, {1, 4, 2}));  // then the older job
    EXPECT_FALSE(ranksBefore({1, 4, 2}, {1, 4, 2}));
}

}  // namespace
}  // namespace tessera::coord
