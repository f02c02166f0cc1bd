// The jobs' events (coordinator/src/job_events.h): numbering, the end of a job, deletion, and
// watchers that wait on their own lock.
#include "job_events.h"

#include <gtest/gtest.h>

#include <chrono>
#include <future>
#include <mutex>
#include <vector>

namespace tessera::coord {
namespace {

using Clock = JobEvents::Clock;

v1::WatchJobReply eventOf(v1::JobState state, const std::string& message = "") {
    v1::WatchJobReply e;
    e.set_kind(v1::EVENT_KIND_STATE);
    e.set_state(state);
    e.set_message(message);
    return e;
}

TEST(JobEvents, NumbersEachJobsEventsFromOneAndReturnsThoseAfterASequence) {
    JobEvents ev;
    ev.push("a", eventOf(v1::JOB_STATE_QUEUED));
    ev.push("b", eventOf(v1::JOB_STATE_QUEUED));
    ev.push("a", eventOf(v1::JOB_STATE_RUNNING));
    std::vector<v1::WatchJobReply> out;
    EXPECT_EQ(ev.wait("a", 0, Clock::now(), &out), JobEvents::Wait::Events);
    ASSERT_EQ(out.size(), 2u);
    EXPECT_EQ(out[0].sequence(), 1u);
    EXPECT_EQ(out[1].sequence(), 2u);
    out.clear();
    EXPECT_EQ(ev.wait("a", 2, Clock::now(), &out), JobEvents::Wait::TimedOut);
    EXPECT_TRUE(out.empty());
    EXPECT_EQ(ev.wait("b", 0, Clock::now(), &out), JobEvents::Wait::Events);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].sequence(), 1u);
}

TEST(JobEvents, AnEndedJobEndsItsWatchAndARetriedOneGoesOn) {
    JobEvents ev;
    ev.open("recovered", /*ended=*/true);  // a done job after a restart: no events
    std::vector<v1::WatchJobReply> out;
    EXPECT_EQ(ev.wait("recovered", 0, Clock::now(), &out), JobEvents::Wait::Ended);
    ev.push("j", eventOf(v1::JOB_STATE_FAILED, "boom"));
    EXPECT_EQ(ev.wait("j", 0, Clock::now(), &out), JobEvents::Wait::Ended);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].message(), "boom");
    ev.push("j", eventOf(v1::JOB_STATE_QUEUED, "retried"));
    out.clear();
    EXPECT_EQ(ev.wait("j", 1, Clock::now(), &out), JobEvents::Wait::Events);
    EXPECT_EQ(ev.wait("j", 2, Clock::now(), &out), JobEvents::Wait::TimedOut);
    // open() of a job that has a log keeps it.
    ev.open("j", /*ended=*/true);
    EXPECT_EQ(ev.wait("j", 2, Clock::now(), &out), JobEvents::Wait::TimedOut);
}

TEST(JobEvents, AWaitingWatcherWakesForItsJobsEventItsDeletionAndTheStop) {
    JobEvents ev;
    ev.open("j", false);
    ev.open("k", false);
    const auto later = Clock::now() + std::chrono::minutes(5);
    auto watch = [&](const std::string& id) {
        return std::async(std::launch::async, [&ev, id, later] {
            std::vector<v1::WatchJobReply> out;
            return ev.wait(id, 0, later, &out);
        });
    };
    auto forEvent = watch("j");
    auto forDeletion = watch("k");
    ev.push("j", eventOf(v1::JOB_STATE_RUNNING));
    ev.erase("k");
    // Bounds on waiting, not timing assertions: each wait returns once woken.
    ASSERT_EQ(forEvent.wait_for(std::chrono::seconds(60)), std::future_status::ready);
    EXPECT_EQ(forEvent.get(), JobEvents::Wait::Events);
    ASSERT_EQ(forDeletion.wait_for(std::chrono::seconds(60)), std::future_status::ready);
    EXPECT_EQ(forDeletion.get(), JobEvents::Wait::Deleted);
    ev.open("j2", false);
    auto forStop = watch("j2");
    ev.stop();
    ASSERT_EQ(forStop.wait_for(std::chrono::seconds(60)), std::future_status::ready);
    EXPECT_EQ(forStop.get(), JobEvents::Wait::Stopping);
}

}  // namespace
}  // namespace tessera::coord
