// The coordinator's managers on their own: a FarmState with jobs and workers put in
// directly, no facade, no background threads, no RPCs and no scene blobs. What each manager
// decides is checked on the state it leaves.
#include <gtest/gtest.h>

#include <filesystem>
#include <future>
#include <limits>
#include <memory>
#include <string>

#include "coordinator_fixture.h"
#include "job_log_ops.h"
#include "lifecycle.h"
#include "merger.h"
#include "scheduler.h"
#include "views.h"

namespace tessera::coord {
namespace {

class Managers : public ::testing::Test {
protected:
    static CoordinatorOptions options() {
        CoordinatorOptions o;
        o.stateDir = std::filesystem::path("managers-test") /
                     ::testing::UnitTest::GetInstance()->current_test_info()->name();
        std::filesystem::remove_all(o.stateDir);
        o.blocklistAfter = 2;
        o.maxAttempts = 3;
        return o;
    }

    // A queued 16x8 job of two 8x8 tiles and `spp` one-sample passes.
    Job& addJob(const std::string& id, int priority = 0, uint64_t spp = 4) {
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
        spec.set_priority(priority);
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
    // The worker leases one unit and reports its render failed; false: it got none.
    bool leaseAndFail(Job& j, const std::string& worker, const std::string& error) {
        v1::LeaseWorkReply out;
        if (sched_.grant(worker, 1, &out) != 1) return false;
        const uint32_t unit = leaseOf(out.lease_id()).unit;
        fleet_.end(out.lease_id(), /*completed=*/true);
        sched_.failUnit(j, unit, worker, error);
        return true;
    }
    // The job whose unit lease `id` names.
    std::string jobOfLease(const std::string& id) { return leaseOf(id).jobId; }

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
    Merger merger_{s_, fleet_, life_, logs_, sched_};
    Views views_{s_, fleet_, events_};
};

TEST_F(Managers, TheSchedulerGrantsTheBestRankedJobsUnitsEachALeaseAndTheJobRuns) {
    Job& plain = addJob("plain");
    Job& urgent = addJob("urgent", 5);
    const std::string w = addWorker("a");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(w, 3, &out), 3u);
    ASSERT_TRUE(out.has_work());
    ASSERT_EQ(out.more_size(), 2);
    EXPECT_EQ(jobOfLease(out.lease_id()), "urgent");
    for (const v1::LeasedUnit& m : out.more()) EXPECT_EQ(jobOfLease(m.lease_id()), "urgent");
    EXPECT_EQ(urgent.rec.state, v1::JOB_STATE_RUNNING);
    EXPECT_EQ(plain.rec.state, v1::JOB_STATE_QUEUED);
    EXPECT_EQ(urgent.units.leased(), 3u);
    EXPECT_EQ(fleet_.leasesOf(w), 3u);
    // A disabled worker gets nothing.
    fleet_.change([](WorkerRegistry& w, LeaseTable&) { w.setMode("a", v1::WORKER_MODE_DISABLED); });
    v1::LeaseWorkReply none;
    EXPECT_EQ(sched_.grant(w, 1, &none), 0u);
    EXPECT_FALSE(none.has_work());
}

TEST_F(Managers, AnExpiredLeaseRequeuesItsUnitWithoutCountingAnAttempt) {
    Job& j = addJob("j");
    const std::string w = addWorker("a");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(w, 1, &out), 1u);
    const uint32_t pendingBefore = uint32_t(j.units.pendingCount());
    sched_.expireLeases();  // its deadline is a lease period away: nothing happens
    EXPECT_TRUE(fleet_.active(out.lease_id()));
    setDeadline(out.lease_id(), Clock::now() - std::chrono::seconds(1));
    sched_.expireLeases();
    EXPECT_FALSE(fleet_.active(out.lease_id()));
    EXPECT_EQ(j.units.pendingCount(), pendingBefore + 1);
    EXPECT_EQ(j.units.leased(), 0u);
    EXPECT_EQ(fleet_.expired(), 1u);
    EXPECT_EQ(j.rec.failedAttempts, 0u);
}

TEST_F(Managers, AFailedUnitGoesBackUntilItsWorkerIsBlocklistedThenAnotherWorkerTakesTheJob) {
    Job& j = addJob("j");
    const std::string a = addWorker("a"), b = addWorker("b");
    for (int k = 0; k < 2; ++k) ASSERT_TRUE(leaseAndFail(j, a, "boom"));
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_RUNNING);
    EXPECT_EQ(j.rec.workerFailures.at(a), 2);
    EXPECT_EQ(j.rec.failedAttempts, 2u);
    v1::LeaseWorkReply forA, forB;
    EXPECT_EQ(sched_.grant(a, 1, &forA), 0u);  // blocklisted from its only job
    ASSERT_EQ(sched_.grant(b, 1, &forB), 1u);
    EXPECT_EQ(jobOfLease(forB.lease_id()), "j");
    EXPECT_EQ(views_.blocklists().at(a), std::vector<std::string>{"j"});
}

TEST_F(Managers, AJobFailsWhenEveryOnlineWorkerIsBlocklistedFromIt) {
    Job& j = addJob("j");
    const std::string a = addWorker("a");
    for (int k = 0; k < 2; ++k) ASSERT_TRUE(leaseAndFail(j, a, "boom"));
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_FAILED);
    EXPECT_NE(j.rec.error.find("every online worker is blocklisted"), std::string::npos)
        << j.rec.error;
    EXPECT_NE(j.rec.error.find("boom"), std::string::npos);
    EXPECT_EQ(s_.store->loadJobs().at(0).state, v1::JOB_STATE_FAILED);
}

TEST_F(Managers, AUnitThatFailsItsAttemptsFailsTheJobAndEndsItsOtherLeases) {
    Job& j = addJob("j", 0, 8);
    const std::string a = addWorker("a");
    s_.opts.blocklistAfter = 100;  // only the unit's own attempts count here
    v1::LeaseWorkReply held;
    ASSERT_EQ(sched_.grant(a, 2, &held), 2u);
    std::string lease = held.lease_id();
    const uint32_t unit = leaseOf(lease).unit;
    for (int k = 0; k < s_.opts.maxAttempts; ++k) {
        if (k > 0) {
            // A failed unit goes back with its place in the order: it is the next one out.
            v1::LeaseWorkReply again;
            ASSERT_EQ(sched_.grant(a, 1, &again), 1u);
            lease = again.lease_id();
            ASSERT_EQ(leaseOf(lease).unit, unit);
        }
        fleet_.end(lease, /*completed=*/true);
        sched_.failUnit(j, unit, a, "again");
        EXPECT_EQ(j.units[unit].attempts, k + 1);
    }
    EXPECT_EQ(j.rec.state, v1::JOB_STATE_FAILED);
    EXPECT_NE(j.rec.error.find("failed 3 times"), std::string::npos) << j.rec.error;
    EXPECT_FALSE(fleet_.active(held.more(0).lease_id()));  // revoked with the job
    EXPECT_EQ(fleet_.leasesOf(a), 0u);
}

TEST_F(Managers, TheMergerMergesEachResultOnceAndAJobWithEveryUnitInIsDone) {
    std::filesystem::create_directories(s_.resultsDir);
    Job& j = addJob("j", 0, 2);  // 2 tiles x 2 passes
    grpc::Status st;
    ASSERT_TRUE(life_.openJournal(j, &st)) << st.error_message();
    const std::string a = addWorker("a");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(a, 4, &out), 4u);
    std::vector<std::pair<std::string, v1::WorkUnit>> units{{out.lease_id(), out.unit()}};
    for (const v1::LeasedUnit& m : out.more()) units.emplace_back(m.lease_id(), m.unit());
    auto send = [&](const std::string& lease, const v1::WorkUnit& u) {
        v1::CompleteWorkRequest req;
        req.set_worker_id(a);
        req.set_lease_id(lease);
        req.set_tile_exr(testing::constantTile(u, 0.5f));
        v1::CompleteWorkReply rep;
        EXPECT_TRUE(merger_.complete(req, &rep).ok());
        return rep;
    };
    for (size_t k = 0; k < units.size(); ++k) {
        EXPECT_TRUE(send(units[k].first, units[k].second).merged());
        EXPECT_EQ(j.units.done(), k + 1);
        EXPECT_EQ(j.rec.state, k + 1 < units.size() ? v1::JOB_STATE_RUNNING : v1::JOB_STATE_DONE);
    }
    const v1::CompleteWorkReply again = send(units[0].first, units[0].second);
    EXPECT_FALSE(again.merged());
    EXPECT_EQ(again.note(), "lease already completed");
    EXPECT_EQ(s_.merges, 4u);
    ASSERT_FALSE(j.rec.resultExr.empty());
    const Image img = readExr(j.rec.resultExr);
    EXPECT_EQ(img.width, 16);
    EXPECT_FLOAT_EQ(img.at(3, 5)[1], 0.5f);
}

// Registrations, heartbeats and the worker list need only the fleet's lock: a call that holds
// the farm's lock for long (a merge, a slow listing) does not hold them up.
TEST_F(Managers, WorkersRegisterAndHeartbeatWhileTheFarmsLockIsHeld) {
    addJob("j");
    const std::string a = addWorker("a");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(a, 1, &out), 1u);
    std::unique_lock<std::mutex> farm(s_.mu);
    auto calls = std::async(std::launch::async, [&] {
        v1::RegisterWorkerRequest reg;
        reg.set_name("b");
        v1::RegisterWorkerReply joined;
        const bool registered = sched_.registerWorker(reg, &joined).ok();
        v1::HeartbeatRequest hb;
        hb.set_worker_id(a);
        hb.add_lease_ids(out.lease_id());
        hb.add_lease_ids("l-not-a-lease");
        v1::HeartbeatReply beat;
        const bool heard = sched_.heartbeat(hb.worker_id(), hb, &beat).ok();
        return registered && heard && beat.revoked_lease_ids_size() == 1 &&
               beat.revoked_lease_ids(0) == "l-not-a-lease" && fleet_.has(joined.worker_id());
    });
    // A bound on waiting, not a timing assertion: calls that needed the farm's lock would
    // finish only once it is released below.
    const std::future_status done = calls.wait_for(std::chrono::seconds(60));
    farm.unlock();
    ASSERT_EQ(done, std::future_status::ready);
    EXPECT_TRUE(calls.get());
    EXPECT_EQ(views_.listWorkers().size(), 2u);
}

TEST_F(Managers, ACancelledJobEndsItsLeasesAndItsLastEventSaysSo) {
    Job& j = addJob("j");
    const std::string a = addWorker("a");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(a, 2, &out), 2u);
    v1::JobState state{};
    ASSERT_TRUE(life_.cancel("j", &state).ok());
    EXPECT_EQ(state, v1::JOB_STATE_CANCELLED);
    EXPECT_EQ(fleet_.leasesOf(a), 0u);
    EXPECT_EQ(j.units.leased(), 0u);
    EXPECT_EQ(j.units.pendingCount(), 0u);
    std::vector<v1::WatchJobReply> events;
    EXPECT_EQ(events_.wait("j", 0, Clock::now(), &events), JobEvents::Wait::Ended);
    ASSERT_FALSE(events.empty());
    EXPECT_EQ(events.back().message(), "cancelled by the client");
    EXPECT_EQ(life_.cancel("nope", &state).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(Managers, ViewsCountUnitsLeasesAndWorkersAcrossJobs) {
    addJob("a");
    addJob("b");
    const std::string w = addWorker("a");
    addWorker("b");
    v1::LeaseWorkReply out;
    ASSERT_EQ(sched_.grant(w, 3, &out), 3u);
    const Views::Metrics m = views_.metrics();
    EXPECT_EQ(m.unitsLeased, 3u);
    EXPECT_EQ(m.leasesActive, 3u);
    EXPECT_EQ(m.unitsPending, 2u * 2u * 4u - 3u);
    EXPECT_EQ(m.workersRegistered, 2u);
    EXPECT_EQ(m.workersOnline, 2u);
    EXPECT_EQ(m.jobsByState.at(v1::JOB_STATE_RUNNING), 2u);  // shared by fairness
    for (const v1::WorkerInfo& i : views_.listWorkers())
        EXPECT_EQ(i.leases(), i.worker_id() == w ? 3u : 0u) << i.name();
}

}  // namespace
}  // namespace tessera::coord
