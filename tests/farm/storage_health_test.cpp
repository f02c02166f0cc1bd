// The storage state does not flap: a state folder that fails again soon after it recovered
// (a disk that is nearly full takes the small write probe but not the next journal record)
// waits longer each time before it counts as working.
#include "storage_health.h"

#include <gtest/gtest.h>

#include <chrono>

namespace tessera::coord {
namespace {

using namespace std::chrono_literals;
using Clock = StorageHealth::Clock;

TEST(StorageHealth, RecoversOnlyAfterTheHoldSinceTheLastFailure) {
    StorageHealth h;
    const Clock::time_point t0 = Clock::now();
    EXPECT_TRUE(h.succeeded(t0));
    h.failed("a journal sync", "No space left on device", t0);
    EXPECT_TRUE(h.failing());
    EXPECT_FALSE(h.succeeded(t0 + 500ms));
    EXPECT_TRUE(h.failing());
    h.failed("a journal sync", "No space left on device", t0 + 600ms);
    EXPECT_FALSE(h.succeeded(t0 + 1500ms));  // a second since the last failure: not yet
    EXPECT_TRUE(h.succeeded(t0 + 1700ms));
    EXPECT_FALSE(h.failing());
    EXPECT_EQ(h.message(), "");
}

// A nearly full disk: the half-second probe succeeds, and the first real write after each
// recovery fails. Over 7 seconds the state changes only a few times, not at every probe.
TEST(StorageHealth, ANearlyFullDiskDoesNotFlap) {
    StorageHealth h;
    const Clock::time_point t0 = Clock::now();
    h.failed("a journal append", "No space left on device", t0);
    int recoveries = 0;
    for (auto t = t0 + 500ms; t <= t0 + 7s; t += 500ms) {
        if (!h.failing()) {
            h.failed("a journal append", "No space left on device", t);
            continue;
        }
        if (h.succeeded(t)) ++recoveries;
    }
    EXPECT_GE(recoveries, 1);
    EXPECT_LE(recoveries, 3);
    // Once it has worked for a while, a new failure waits only the shortest hold again.
    StorageHealth g;
    g.failed("x", "EIO", t0);
    ASSERT_TRUE(g.succeeded(t0 + 1s));
    ASSERT_TRUE(g.succeeded(t0 + 40s));
    g.failed("x", "EIO", t0 + 41s);
    EXPECT_TRUE(g.succeeded(t0 + 42s));
}

}  // namespace
}  // namespace tessera::coord
