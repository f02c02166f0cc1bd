// Which workers may take a job's units, and what happens when none may: a failed unit goes to
// another worker first, and a job that no online worker may take any more fails with the
// reason whenever that becomes true (a worker leaves, goes offline, is disabled or
// blocklisted), yet never only because no worker is online at all.
#include <gtest/gtest.h>

#include <filesystem>
#include <limits>
#include <memory>
#include <set>
#include <string>

#include "coordinator_fixture.h"
#include "hostile_fixture.h"
#include "job_log_ops.h"
#include "lifecycle.h"
#include "operations.h"
#include "scheduler.h"
#include "views.h"

namespace tessera::coord {
namespace {

// The managers on a FarmState of their own, as in managers_test.cpp.
class JobTakers : public ::testing::Test {
protected:
    static CoordinatorOptions options() {
        CoordinatorOptions o;
        o.stateDir = std::filesystem::path("job-takers-test") /
                     ::testing::UnitTest::GetInstance()->current_test_info()->name();
        std::filesystem::remove_all(o.stateDir);
        o.blocklistAfter = 2;
        o.maxAttempts = 3;
        return o;
    }
    // A queued 16x8 job of two 8x8 tiles and `spp` one-sample passes.
    Job& addJob(const std::string& id, uint64_t spp = 4) {
        auto j = std::make_unique<Job>();
        j->rec.id = id;
        j->rec.state = v1::JOB_STATE_QUEUED;
        j->order = s_.jobs.nextOrder();
        v1::JobSpec& spec = j->rec.spec;
        spec.set_width(16);
        spec.set_height(8);
        spec.set_tile_size(8);
        spec.set_spp(spp);
        spec.set_pass_spp(1);
        j->units = UnitBook(unitLayoutOf(spec), std::numeric_limits<uint64_t>::max());
        j->units.scheduleInitial();
        return s_.jobs.add(std::move(j));
    }
    std::string addWorker(const std::string& name) {
        WorkerRecord r;
        r.id = "w-" + name;
        r.name = name;
        r.threads = 1;
        fleet_.add(r, {});
        return r.id;
    }
    // The unit the worker is granted next; -1: none.
    int64_t leaseOne(const std::string& worker, std::string* leaseId = nullptr) {
        v1::LeaseWorkReply out;
        if (sched_.grant(worker, 1, &out) != 1) return -1;
        if (leaseId) *leaseId = out.lease_id();
        return leaseOf(out.lease_id()).unit;
    }
    // The worker leases one unit and reports its render failed; the unit, -1: it got none.
    int64_t leaseAndFail(Job& j, const std::string& worker) {
        std::string lease;
        const int64_t unit = leaseOne(worker, &lease);
        if (unit < 0) return unit;
        fleet_.end(lease, /*completed=*/true);
        sched_.failUnit(j, uint32_t(unit), worker, "boom from " + worker);
        return unit;
    }
    // Not seen for longer than the registry waits before it calls a worker offline.
    void silence(const std::string& worker) {
        fleet_.change([&](WorkerRegistry& w, LeaseTable&) {
            w.find(worker)->lastSeen -= std::chrono::hours(1);
        });
    }
    // `a` is blocklisted from `j` (two failed units), `b` still may take it.
    void blocklistA(Job& j, const std::string& a) {
        ASSERT_GE(leaseAndFail(j, a), 0);
        ASSERT_GE(leaseAndFail(j, a), 0);
        ASSERT_EQ(j.rec.workerFailures.at(a), s_.opts.blocklistAfter);
        ASSERT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
    }
    static bool failedForNoTaker(const Job& j) {
        return j.rec.state == v1::JOB_STATE_FAILED &&
               j.rec.error.find("is blocklisted from the job") != std::string::npos;
    }

    LeaseTable::Lease leaseOf(const std::string& id) { return testing::leaseOf(fleet_, id); }
    void setDeadline(const std::string& id, Clock::time_point t) {
        testing::setDeadline(fleet_, id, t);
    }

    FarmState s_{options(), std::make_unique<MemoryStateStore>()};
    Fleet fleet_{std::chrono::seconds(10), std::chrono::minutes(10), 1000, s_.workCv};
    JobEvents events_;
    JobLogs logs_{s_};
    JobLifecycle life_{s_, fleet_, events_, logs_};
    Scheduler sched_{s_, fleet_, life_};
    Views views_{s_, fleet_, events_};
    Operations ops_{s_, fleet_, events_, life_, logs_, sched_, views_};
};

TEST_F(JobTakers, AFailedUnitGoesToAnotherWorkerFirstAndBackWhenNoneIsLeft) {
    Job& j = addJob("j");
    s_.opts.blocklistAfter = 100;  // only the unit's own attempts count here
    const std::string a = addWorker("a"), b = addWorker("b");
    const int64_t u = leaseAndFail(j, a);
    ASSERT_GE(u, 0);
    // First in the queue again, yet not a's while b may take it.
    const int64_t other = leaseOne(a);
    ASSERT_GE(other, 0);
    EXPECT_NE(other, u);
    std::string lease;
    ASSERT_EQ(leaseOne(b, &lease), u);
    // b fails it too: either may have it now, rather than neither.
    fleet_.end(lease, /*completed=*/true);
    sched_.failUnit(j, uint32_t(u), b, "boom from b");
    EXPECT_EQ(leaseOne(a, &lease), u);
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
    fleet_.end(lease, /*completed=*/false);
    ASSERT_TRUE(j.units.giveBack(uint32_t(u)));

    // A unit only a failed: back to a once b is gone.
    Job& k = addJob("k");
    k.rec.spec.set_priority(1);
    const int64_t v = leaseAndFail(k, a);
    ASSERT_GE(v, 0);
    EXPECT_NE(leaseOne(a), v);
    ASSERT_TRUE(sched_.deregisterWorker(b).ok());
    EXPECT_EQ(leaseOne(a), v);
}

TEST_F(JobTakers, AJobFailsWhenItsLastEligibleWorkerDeregisters) {
    Job& j = addJob("j");
    const std::string a = addWorker("a"), b = addWorker("b");
    blocklistA(j, a);
    ASSERT_TRUE(sched_.deregisterWorker(b).ok());
    EXPECT_TRUE(failedForNoTaker(j)) << farm::stateName(j.rec.state) << ": " << j.rec.error;
    EXPECT_NE(j.rec.error.find("boom from w-a"), std::string::npos) << j.rec.error;
    EXPECT_EQ(s_.store->loadJobs().at(0).state, v1::JOB_STATE_FAILED);
}

TEST_F(JobTakers, AJobFailsWhenItsLastEligibleWorkerGoesOffline) {
    Job& j = addJob("j");
    const std::string a = addWorker("a"), b = addWorker("b");
    blocklistA(j, a);
    sched_.expireLeases();  // the reaper's round: nothing changed yet
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
    silence(b);
    sched_.expireLeases();
    EXPECT_TRUE(failedForNoTaker(j)) << farm::stateName(j.rec.state) << ": " << j.rec.error;
    EXPECT_NE(j.rec.error.find("offline"), std::string::npos) << j.rec.error;
}

TEST_F(JobTakers, AJobFailsWhenItsLastEligibleWorkerIsDisabled) {
    Job& j = addJob("j");
    const std::string a = addWorker("a"), b = addWorker("b");
    blocklistA(j, a);
    std::vector<v1::WorkerInfo> shown;
    ASSERT_TRUE(ops_.setWorkerMode("b", v1::WORKER_MODE_DISABLED, &shown).ok());
    EXPECT_TRUE(failedForNoTaker(j)) << farm::stateName(j.rec.state) << ": " << j.rec.error;
}

TEST_F(JobTakers, AJobWaitsWhenNoWorkerIsOnlineAtAll) {
    Job& j = addJob("j");
    const std::string a = addWorker("a"), b = addWorker("b");
    blocklistA(j, a);
    silence(a);
    sched_.expireLeases();
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);  // b may take it
    silence(b);
    sched_.expireLeases();
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING) << j.rec.error;  // a worker may come later
    const std::string c = addWorker("c");
    EXPECT_GE(leaseOne(c), 0);
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
}

TEST_F(JobTakers, AJobWhoseLastUnitsAreOutWaitsForThemAndFailsOnlyWhenTheyComeBack) {
    Job& j = addJob("j", 1);  // two units
    const std::string a = addWorker("a"), b = addWorker("b");
    std::string lb;
    ASSERT_GE(leaseAndFail(j, a), 0);
    ASSERT_GE(leaseOne(b, &lb), 0);    // the unit a failed, or the other one
    ASSERT_GE(leaseAndFail(j, a), 0);  // what is left
    ASSERT_EQ(j.rec.workerFailures.at(a), 2);
    std::string lb2;
    ASSERT_GE(leaseOne(b, &lb2), 0);
    ASSERT_FALSE(j.units.hasPending());
    // b drains: it takes no more work, yet what it holds may still come in.
    std::vector<v1::WorkerInfo> shown;
    ASSERT_TRUE(ops_.setWorkerMode("b", v1::WORKER_MODE_DRAIN, &shown).ok());
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
    // Its leases expire: nobody may take those units any more.
    for (const std::string& l : {lb, lb2}) setDeadline(l, Clock::now());
    sched_.expireLeases();
    EXPECT_TRUE(failedForNoTaker(j)) << farm::stateName(j.rec.state) << ": " << j.rec.error;
}

}  // namespace

namespace testing {
namespace {

// The same through raw gRPC: a bad worker among busy ones.
class JobTakersRpc : public HostileTest {};

TEST_F(JobTakersRpc, ABadWorkerCannotBurnAUnitsAttemptsWhileOthersAreBusy) {
    opts_.maxAttempts = 3;
    opts_.blocklistAfter = 3;
    start();
    const std::string id = submitOk(spec(4));  // 2 tiles x 4 passes
    const std::string good = registerWorker("good"), bad = registerWorker("bad");
    v1::LeaseWorkReply busy;
    ASSERT_TRUE(lease(good, &busy));
    std::set<uint32_t> failed;
    for (int k = 0; k < opts_.blocklistAfter; ++k) {
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(bad, &l));
        failed.insert(l.unit().unit());
        v1::CompleteWorkRequest r;
        r.set_worker_id(bad);
        r.set_lease_id(l.lease_id());
        r.set_error("this worker cannot render");
        v1::CompleteWorkReply rep;
        ASSERT_TRUE(completeRaw(r, &rep).ok());
    }
    EXPECT_EQ(failed.size(), size_t(opts_.blocklistAfter)) << "each retry went elsewhere";
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_RUNNING) << job(id).error();
    v1::LeaseWorkReply none;
    EXPECT_FALSE(lease(bad, &none)) << "blocklisted";
    ASSERT_TRUE(complete(good, busy, tileFor(busy.unit(), 0.5f, 1)).merged());
    renderAll(good);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
}

TEST_F(JobTakersRpc, AJobFailsWhenTheOnlyEligibleWorkerLeavesAnIdleBlocklistedOne) {
    opts_.blocklistAfter = 1;
    start();
    const std::string id = submitOk(spec(4));
    const std::string idle = registerWorker("idle"), other = registerWorker("other");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(idle, &l));
    v1::CompleteWorkRequest r;
    r.set_worker_id(idle);
    r.set_lease_id(l.lease_id());
    r.set_error("refused");
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(r, &rep).ok());
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_RUNNING);
    v1::DeregisterWorkerRequest d;
    d.set_worker_id(other);
    v1::DeregisterWorkerReply dr;
    auto c = ctx();
    ASSERT_TRUE(worker_->DeregisterWorker(c.get(), d, &dr).ok());
    const v1::JobInfo info = job(id);
    EXPECT_EQ(info.state(), v1::JOB_STATE_FAILED);
    EXPECT_NE(info.error().find("blocklisted from the job"), std::string::npos) << info.error();
}

}  // namespace
}  // namespace testing
}  // namespace tessera::coord
