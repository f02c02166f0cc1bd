// Job and worker control in-process: retry starts an ended job over, delete forgets a
// job and its files, the unit list shows attempts and their errors, drain / disable /
// enable, clearing a blocklist, a worker's deregistration, and one coordinator per state.
#include <gtest/gtest.h>

#include <filesystem>

#include "coordinator_fixture.h"
#include "state_lock.h"
#include "tessera/error.h"

using namespace tessera;
using namespace tessera::coord;
using namespace std::chrono_literals;
using tessera::coord::testing::CoordinatorTest;

namespace {

v1::ListUnitsReply unitsOf(Coordinator& c, const std::string& job, bool failedOnly = false) {
    v1::ListUnitsRequest r;
    r.set_job_id(job);
    r.set_failed_only(failedOnly);
    v1::ListUnitsReply out;
    EXPECT_TRUE(c.units(r, &out).ok());
    return out;
}

TEST_F(CoordinatorTest, RetryStartsAFailedJobOverWithFreshAttempts) {
    start();
    std::string job = submit(0, 2, 1);  // 2 tiles x 2 passes
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_TRUE(complete(w, l, 0.5f).merged());
    // One unit fails three times (the default --max-attempts): the job fails.
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(lease(w, &l));
        fail(w, l, "boom " + std::to_string(i));
    }
    ASSERT_EQ(info(job).state(), v1::JOB_STATE_FAILED);
    v1::ListUnitsReply failed = unitsOf(*c_, job, true);
    ASSERT_EQ(failed.total(), 1u);
    EXPECT_EQ(failed.units(0).attempts(), 3u);
    ASSERT_EQ(failed.units(0).failures_size(), 3);
    EXPECT_EQ(failed.units(0).failures(2).error(), "boom 2");
    EXPECT_EQ(failed.units(0).failures(0).worker(), "w");

    // Retry is refused for jobs that are not failed or cancelled, and for unknown ones.
    v1::JobInfo j;
    EXPECT_EQ(c_->retry("nope", &j).error_code(), grpc::StatusCode::NOT_FOUND);
    ASSERT_TRUE(c_->retry(job, &j).ok());
    EXPECT_EQ(j.state(), v1::JOB_STATE_QUEUED);
    EXPECT_EQ(j.units_done(), 0u);  // an ended job keeps no merge buffers
    EXPECT_TRUE(j.error().empty());
    EXPECT_EQ(c_->retry(job, &j).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_EQ(unitsOf(*c_, job, true).total(), 0u);
    // The worker is blocklisted after its three failures: clear that, then finish the job.
    ASSERT_FALSE(lease(w, &l));
    std::vector<std::string> cleared;
    ASSERT_TRUE(c_->clearBlocklist("w", "", &cleared).ok());
    EXPECT_EQ(cleared, std::vector<std::string>{job});
    int merged = 0;
    while (lease(w, &l)) merged += complete(w, l, 0.5f).merged();
    EXPECT_EQ(merged, 4);
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 0.5f);
    // Units show who rendered them.
    v1::ListUnitsReply all = unitsOf(*c_, job);
    ASSERT_EQ(all.total(), 4u);
    for (const auto& u : all.units()) {
        EXPECT_EQ(u.state(), v1::UNIT_STATE_DONE);
        EXPECT_EQ(u.worker(), "w");
        EXPECT_EQ(u.attempts(), 0u);
    }
}

TEST_F(CoordinatorTest, RetryOfACancelledJobAfterARestartStartsOver) {
    start(10s, /*sqlite=*/true);
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    complete(w, l, 0.5f);
    v1::JobState st;
    ASSERT_TRUE(c_->cancel(job, &st).ok());
    c_.reset();
    start(10s, /*sqlite=*/true);
    v1::JobInfo j;
    ASSERT_TRUE(c_->retry(job, &j).ok());
    EXPECT_EQ(j.units_done(), 0u);
    w = worker("w");
    int merged = 0;
    while (lease(w, &l)) merged += complete(w, l, 0.25f).merged();
    EXPECT_EQ(merged, 4);
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
}

TEST_F(CoordinatorTest, DeleteForgetsTheJobAndItsFiles) {
    start(10s, /*sqlite=*/true);
    std::string done = submit(5, 1, 1), running = submit(0, 4, 1);  // `done` first
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 2; ++i) {
        ASSERT_TRUE(lease(w, &l));
        complete(w, l, 1.0f);
    }
    ASSERT_EQ(info(done).state(), v1::JOB_STATE_DONE);
    const auto exr = dir_ / "results" / (done + ".exr");
    ASSERT_TRUE(std::filesystem::exists(exr));
    ASSERT_TRUE(lease(w, &l));  // `running` holds a lease now
    v1::JobState before;
    ASSERT_TRUE(c_->remove(done, &before).ok());
    EXPECT_EQ(before, v1::JOB_STATE_DONE);
    EXPECT_FALSE(std::filesystem::exists(exr));
    ASSERT_TRUE(c_->remove(running, &before).ok());
    EXPECT_EQ(before, v1::JOB_STATE_RUNNING);
    EXPECT_FALSE(std::filesystem::exists(dir_ / "jobs" / running));
    // The deleted job's lease is gone: its late result is dropped, not a crash.
    EXPECT_FALSE(complete(w, l, 1.0f).merged());
    v1::JobInfo j;
    EXPECT_EQ(c_->getJob(done, &j).error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(c_->remove(done, &before).error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_TRUE(c_->listJobs().empty());
    // And it stays gone after a restart.
    c_.reset();
    start(10s, /*sqlite=*/true);
    EXPECT_TRUE(c_->listJobs().empty());
}

TEST_F(CoordinatorTest, DrainDisableAndEnableAWorkerByName) {
    start();
    std::string job = submit(0, 4, 1);
    std::string w = worker("render-07");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    std::vector<v1::WorkerInfo> ws;
    ASSERT_TRUE(c_->setWorkerMode("render-07", v1::WORKER_MODE_DRAIN, &ws).ok());
    ASSERT_EQ(ws.size(), 1u);
    EXPECT_EQ(ws[0].mode(), v1::WORKER_MODE_DRAIN);
    ASSERT_EQ(ws[0].job_ids_size(), 1);
    EXPECT_EQ(ws[0].job_ids(0), job);
    // Draining: the unit it holds still merges, it gets no new one.
    EXPECT_TRUE(complete(w, l, 1.0f).merged());
    v1::LeaseWorkReply next;
    EXPECT_FALSE(lease(w, &next));
    // Enabled again it works; disabled, the unit it holds goes back to the queue at once.
    ws.clear();
    ASSERT_TRUE(c_->setWorkerMode(w, v1::WORKER_MODE_ACTIVE, &ws).ok());
    ASSERT_TRUE(lease(w, &l));
    ws.clear();
    ASSERT_TRUE(c_->setWorkerMode("render-07", v1::WORKER_MODE_DISABLED, &ws).ok());
    EXPECT_EQ(ws[0].leases(), 0u);
    EXPECT_EQ(info(job).units_leased(), 0u);
    EXPECT_FALSE(complete(w, l, 1.0f).merged());
    // A worker that registers again under the name keeps the mode.
    std::string again = worker("render-07");
    EXPECT_FALSE(lease(again, &next));
    std::string other = worker("render-08");
    ASSERT_TRUE(lease(other, &next));
    EXPECT_EQ(next.unit().unit(), l.unit().unit());
    ws.clear();
    EXPECT_EQ(c_->setWorkerMode("nobody", v1::WORKER_MODE_DRAIN, &ws).error_code(),
              grpc::StatusCode::NOT_FOUND);
}

TEST_F(CoordinatorTest, DeregisteredWorkerIsStoppedAndItsUnitRequeued) {
    start();
    std::string job = submit(0, 1, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(c_->deregisterWorker(w).ok());
    auto ws = c_->listWorkers();
    ASSERT_EQ(ws.size(), 1u);
    EXPECT_TRUE(ws[0].stopped());
    EXPECT_FALSE(ws[0].online());
    EXPECT_EQ(ws[0].leases(), 0u);
    EXPECT_EQ(info(job).units_leased(), 0u);
    std::string w2 = worker("w2");
    v1::LeaseWorkReply l2;
    ASSERT_TRUE(lease(w2, &l2));
    EXPECT_EQ(l2.unit().unit(), l.unit().unit());
    EXPECT_EQ(c_->deregisterWorker("nobody").error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(StateLock, RefusesASecondOwnerByName) {
    const std::filesystem::path dir = "state-lock-test";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    {
        StateLock first(dir);
        first.describe("listening on 127.0.0.1:7411");
        try {
            StateLock second(dir);
            FAIL() << "a second lock on the same folder was granted";
        } catch (const Error& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find("is in use by tessera-coordinator pid"), std::string::npos) << msg;
            EXPECT_NE(msg.find("listening on 127.0.0.1:7411"), std::string::npos) << msg;
        }
    }
    // Released with its holder.
    StateLock again(dir);
}

}  // namespace
