// The worker registry and the unit rates on their own, without a coordinator.
#include "worker_registry.h"

#include <gtest/gtest.h>

#include "unit_rates.h"

namespace tessera::coord {
namespace {

using namespace std::chrono_literals;
using Clock = WorkerRegistry::Clock;

WorkerRecord record(const std::string& id, const std::string& name, int threads = 2) {
    WorkerRecord r;
    r.id = id;
    r.name = name;
    r.threads = threads;
    return r;
}

TEST(WorkerRegistry, AWorkerIsOnlineUntilItIsNotSeenOrStops) {
    WorkerRegistry reg(10s);
    const Clock::time_point t0 = Clock::now();
    reg.add(record("w-1", "a"), t0);
    EXPECT_TRUE(reg.online(*reg.find("w-1"), t0 + 9s));
    EXPECT_FALSE(reg.online(*reg.find("w-1"), t0 + 10s));
    EXPECT_TRUE(reg.touch("w-1", t0 + 9s));
    EXPECT_EQ(reg.onlineCount(t0 + 15s), 1u);
    EXPECT_FALSE(reg.touch("w-unknown", t0));
    reg.find("w-1")->stopped = true;
    EXPECT_EQ(reg.onlineCount(t0 + 9s), 0u);
}

TEST(WorkerRegistry, NamesThreadsAndMatchingByIdOrName) {
    WorkerRegistry reg(10s);
    reg.add(record("w-1", "render-a", 8));
    reg.add(record("w-2", "render-a", 4));
    reg.add(record("w-3", "render-b"));
    EXPECT_EQ(reg.nameOf("w-3"), "render-b");
    EXPECT_EQ(reg.nameOf("w-gone"), "w-gone");
    EXPECT_EQ(reg.threadsOf("w-1"), 8);
    EXPECT_EQ(reg.threadsOf("w-gone"), 0);
    EXPECT_EQ(reg.match("render-a"), (std::vector<std::string>{"w-1", "w-2"}));
    EXPECT_EQ(reg.match("w-2"), (std::vector<std::string>{"w-2"}));
    EXPECT_TRUE(reg.match("nobody").empty());
}

TEST(WorkerRegistry, AModeIsKeptByNameAcrossReRegistration) {
    WorkerRegistry reg(10s);
    reg.add(record("w-1", "render-a"));
    EXPECT_TRUE(reg.takesWork("w-1"));
    reg.setMode("render-a", v1::WORKER_MODE_DRAIN);
    EXPECT_FALSE(reg.takesWork("w-1"));
    reg.add(record("w-9", "render-a"));  // the same machine, registered again
    EXPECT_FALSE(reg.takesWork("w-9"));
    reg.setMode("render-a", v1::WORKER_MODE_ACTIVE);
    EXPECT_TRUE(reg.takesWork("w-9"));
    EXPECT_EQ(reg.modeOf("render-a"), v1::WORKER_MODE_ACTIVE);
}

TEST(UnitRates, FallBackToEveryScenesRateAndForgetOldUnits) {
    UnitRates r;
    EXPECT_EQ(r.rate("scene-a"), 0.0);
    r.note("scene-a", 1000, 1.0);
    EXPECT_DOUBLE_EQ(r.rate("scene-a"), 1000.0);
    EXPECT_DOUBLE_EQ(r.rate("scene-b"), 1000.0);  // no measurement of its own yet
    r.note("scene-b", 100, 1.0);
    EXPECT_DOUBLE_EQ(r.rate("scene-b"), 100.0);
    // A rate that changes is followed: after many units the old one no longer counts.
    for (int i = 0; i < 400; ++i) r.note("scene-a", 4000, 1.0);
    EXPECT_NEAR(r.rate("scene-a"), 4000.0, 1.0);
    // Nonsense is ignored.
    r.note("scene-c", 100, -1.0);
    r.note("scene-c", 100, std::nan(""));
    EXPECT_EQ(r.size(), 3u);  // a, b and the all-scenes key
}

}  // namespace
}  // namespace tessera::coord
