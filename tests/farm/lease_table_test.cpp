// The lease table on its own: active leases, the answers for ended ones, and its bound.
#include "lease_table.h"

#include <gtest/gtest.h>

namespace tessera::coord {
namespace {

using namespace std::chrono_literals;
using Clock = LeaseTable::Clock;

LeaseTable::Lease lease(const std::string& id, const std::string& worker = "w1",
                        const std::string& job = "j1", uint32_t unit = 0) {
    return {id, job, worker, unit, Clock::now() + 10s, {}};
}

TEST(LeaseTable, EndedLeasesAnswerWhoHeldThemAndWhetherAnswered) {
    LeaseTable t;
    t.add(lease("a", "w1"));
    t.add(lease("b", "w2"));
    ASSERT_NE(t.find("a"), nullptr);
    EXPECT_EQ(t.find("a")->workerId, "w1");
    EXPECT_EQ(t.countOf("w1"), 1u);
    t.end("a", /*completed=*/true);
    EXPECT_EQ(t.find("a"), nullptr);
    ASSERT_NE(t.ended("a"), nullptr);
    EXPECT_TRUE(t.ended("a")->completed);
    EXPECT_EQ(t.ended("a")->workerId, "w1");
    EXPECT_EQ(t.countOf("w1"), 0u);
    // Expired: the worker's late result is dropped once, then "already completed".
    t.endIf([](const LeaseTable::Lease& l) { return l.id == "b"; },
            [](const LeaseTable::Lease&) {});
    ASSERT_NE(t.ended("b"), nullptr);
    EXPECT_FALSE(t.ended("b")->completed);
    t.markCompleted("b");
    EXPECT_TRUE(t.ended("b")->completed);
    EXPECT_EQ(t.ended("never"), nullptr);
    EXPECT_EQ(t.activeCount(), 0u);
}

TEST(LeaseTable, EndIfVisitsOnlyMatchingLeases) {
    LeaseTable t;
    for (int i = 0; i < 10; ++i) t.add(lease("l" + std::to_string(i), i % 2 ? "odd" : "even"));
    int visited = 0;
    t.endIf([](const LeaseTable::Lease& l) { return l.workerId == "odd"; },
            [&](const LeaseTable::Lease& l) {
                EXPECT_EQ(l.workerId, "odd");
                ++visited;
            });
    EXPECT_EQ(visited, 5);
    EXPECT_EQ(t.activeCount(), 5u);
    EXPECT_EQ(t.countOf("odd"), 0u);
    EXPECT_EQ(t.countOf("even"), 5u);
}

TEST(LeaseTable, RecordOfEndedLeasesIsBoundedByCount) {
    LeaseTable t(std::chrono::hours(1), /*maxEnded=*/100);
    for (int i = 0; i < 10000; ++i) {
        const std::string id = "l" + std::to_string(i);
        t.add(lease(id));
        t.end(id, true);
    }
    EXPECT_EQ(t.endedCount(), 100u);
    EXPECT_EQ(t.ended("l0"), nullptr);     // forgotten: answered as unknown
    EXPECT_NE(t.ended("l9999"), nullptr);  // the latest are kept
    EXPECT_NE(t.ended("l9900"), nullptr);
    EXPECT_EQ(t.ended("l9899"), nullptr);
}

TEST(LeaseTable, RecordOfEndedLeasesIsBoundedByAge) {
    LeaseTable t(std::chrono::milliseconds(1000), /*maxEnded=*/1000000);
    const auto t0 = Clock::now();
    for (int i = 0; i < 50; ++i) {
        const std::string id = "old" + std::to_string(i);
        t.add(lease(id));
        t.end(id, true, t0);
    }
    EXPECT_EQ(t.endedCount(), 50u);
    t.add(lease("new"));
    t.end("new", true, t0 + 2s);  // ending a lease later drops what is older than keepFor
    EXPECT_EQ(t.endedCount(), 1u);
    EXPECT_NE(t.ended("new"), nullptr);
    // A sweep that ends nothing prunes as well (the reaper runs one periodically).
    t.endIf([](const LeaseTable::Lease&) { return false; }, [](const LeaseTable::Lease&) {},
            t0 + 5s);
    EXPECT_EQ(t.endedCount(), 0u);
}

TEST(LeaseTable, ForgetJobsDropsOnlyTheEndedLeasesOfThoseJobs) {
    LeaseTable t;
    for (int i = 0; i < 6; ++i) {
        LeaseTable::Lease l = lease("l" + std::to_string(i));
        l.jobId = i % 2 ? "gone" : "kept";
        t.add(l);
        if (i < 4) t.end(l.id, true);
    }
    EXPECT_EQ(t.forgetJobs({"gone"}), 2u);
    EXPECT_EQ(t.endedCount(), 2u);
    EXPECT_EQ(t.ended("l1"), nullptr);
    EXPECT_NE(t.ended("l0"), nullptr);
    EXPECT_NE(t.ended("l2"), nullptr);
    EXPECT_EQ(t.activeCount(), 2u);  // active leases are not a removed job's
    EXPECT_EQ(t.forgetJobs({"gone"}), 0u);
    // The age order still prunes what is left, and nothing forgotten comes back.
    t.end("l4", true, Clock::now() + std::chrono::hours(1));
    EXPECT_EQ(t.endedCount(), 1u);
    EXPECT_NE(t.ended("l4"), nullptr);
}

}  // namespace
}  // namespace tessera::coord
