// A job's event log on its own: numbering, the bound, and what a late watcher gets.
#include "event_log.h"

#include <gtest/gtest.h>

namespace tessera::coord {
namespace {

v1::WatchJobReply unitDone(uint32_t done) {
    v1::WatchJobReply e;
    e.set_kind(v1::EVENT_KIND_UNIT_DONE);
    e.set_units_done(done);
    return e;
}

TEST(EventLog, NumbersEventsFromOneAndReturnsThoseAfterASequence) {
    EventLog log;
    EXPECT_FALSE(log.hasAfter(0));
    for (uint32_t i = 1; i <= 5; ++i) log.push(unitDone(i));
    EXPECT_TRUE(log.hasAfter(4));
    EXPECT_FALSE(log.hasAfter(5));
    std::vector<v1::WatchJobReply> out;
    log.since(3, &out);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(out[0].sequence(), 4u);
    EXPECT_EQ(out[1].sequence(), 5u);
    EXPECT_EQ(out[1].units_done(), 5u);
}

TEST(EventLog, HoldsOnlyTheLatestEventsAndNumbersOnWithoutGaps) {
    EventLog log(100);
    for (uint32_t i = 1; i <= 1000; ++i) log.push(unitDone(i));
    EXPECT_EQ(log.size(), 100u);
    EXPECT_EQ(log.nextSequence(), 1001u);
    // A watcher from the start gets the held window, in order, ending with the latest.
    std::vector<v1::WatchJobReply> out;
    log.since(0, &out);
    ASSERT_EQ(out.size(), 100u);
    EXPECT_EQ(out.front().sequence(), 901u);
    for (size_t i = 1; i < out.size(); ++i) EXPECT_EQ(out[i].sequence(), out[i - 1].sequence() + 1);
    EXPECT_EQ(out.back().units_done(), 1000u);
    // One that kept up loses nothing.
    out.clear();
    log.since(990, &out);
    ASSERT_EQ(out.size(), 10u);
    EXPECT_EQ(out.front().sequence(), 991u);
}

}  // namespace
}  // namespace tessera::coord
