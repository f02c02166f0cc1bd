// The job table on its own: which job a worker's next unit comes from, the limits it counts
// and the listing in submission order.
#include "job_table.h"

#include <gtest/gtest.h>

#include <limits>

namespace tessera::coord {
namespace {

std::unique_ptr<Job> job(JobTable& t, const std::string& id, int priority = 0,
                         v1::JobState state = v1::JOB_STATE_QUEUED) {
    auto j = std::make_unique<Job>();
    j->rec.id = id;
    j->rec.state = state;
    j->rec.client = "c";
    j->order = t.nextOrder();
    j->memoryBytes = 100;
    v1::JobSpec& s = j->rec.spec;
    s.set_width(8);
    s.set_height(8);
    s.set_tile_size(8);
    s.set_spp(2);
    s.set_priority(priority);
    j->units = UnitBook(unitLayoutOf(s), std::numeric_limits<uint64_t>::max());
    j->units.scheduleInitial();
    return j;
}

TEST(JobTable, AWorkersNextUnitComesFromTheBestRankedJobItMayTake) {
    JobTable t;
    Job& a = t.add(job(t, "a"));
    Job& b = t.add(job(t, "b"));
    Job& urgent = t.add(job(t, "urgent", 5));
    t.add(job(t, "over", 9, v1::JOB_STATE_CANCELLED));
    EXPECT_EQ(t.pickFor("w", 3), &urgent);
    urgent.units.stopAll();            // nothing waits in it
    EXPECT_EQ(t.pickFor("w", 3), &a);  // the older of two equally served
    a.served = 1;
    EXPECT_EQ(t.pickFor("w", 3), &b);  // the one served fewer units
    b.rec.workerFailures["w"] = 3;     // b blocklisted w
    EXPECT_EQ(t.pickFor("w", 3), &a);
    EXPECT_EQ(t.pickFor("other", 3), &b);
    EXPECT_EQ(t.blocklists(3).at("w"), std::vector<std::string>{"b"});
    EXPECT_TRUE(t.blocklists(4).empty());
    a.units.stopAll();
    EXPECT_EQ(t.pickFor("w", 3), nullptr);
}

TEST(JobTable, CountsMemoryAndActiveJobsOfTheJobsNotOver) {
    JobTable t;
    t.add(job(t, "a"));
    t.add(job(t, "b", 0, v1::JOB_STATE_RUNNING));
    t.add(job(t, "c", 0, v1::JOB_STATE_DONE));
    EXPECT_EQ(t.memoryReserved(), 200u);
    EXPECT_EQ(t.activeOf("c"), 2u);
    EXPECT_EQ(t.activeOf("someone else"), 0u);
}

TEST(JobTable, PagesFollowTheSubmissionOrder) {
    JobTable t;
    for (const char* id : {"z", "y", "x", "w", "v"}) t.add(job(t, id));
    bool more = false;
    std::vector<const Job*> p = t.page(0, 2, &more);
    ASSERT_EQ(p.size(), 2u);
    EXPECT_EQ(p[0]->rec.id, "z");
    EXPECT_EQ(p[1]->rec.id, "y");
    EXPECT_TRUE(more);
    p = t.page(p.back()->order, 10, &more);
    ASSERT_EQ(p.size(), 3u);
    EXPECT_EQ(p[2]->rec.id, "v");
    EXPECT_FALSE(more);
    t.erase("x");
    EXPECT_EQ(t.page(2, 10, &more).front()->rec.id, "w");
    // A recovered job's order is never handed out again.
    t.sawOrder(41);
    EXPECT_EQ(t.nextOrder(), 42u);
}

}  // namespace
}  // namespace tessera::coord
