// Several units per call: LeaseWork's max_units, the next units in a CompleteWork reply, and
// leases a worker gives back unrendered. Each unit keeps a lease of its own, so renewal,
// expiry, the holder check and idempotence are those of single leases.
#include <gtest/gtest.h>

#include <set>
#include <thread>

#include "coordinator_fixture.h"

using namespace tessera;
using namespace tessera::coord;
using namespace std::chrono_literals;
using tessera::coord::testing::CoordinatorTest;

namespace {

class LeaseBatchTest : public CoordinatorTest {
protected:
    v1::LeaseWorkReply leaseMany(const std::string& w, uint32_t n) {
        v1::LeaseWorkReply out;
        EXPECT_TRUE(c_->lease(w, 0ms, &out, n).ok());
        return out;
    }
    static std::vector<v1::LeaseWorkReply> units(const v1::LeaseWorkReply& r) {
        return splitUnits(r);
    }
    // The leases of `ids` the coordinator no longer knows as the worker's.
    std::vector<std::string> revoked(const std::string& w, const std::vector<std::string>& ids) {
        v1::HeartbeatRequest hb;
        hb.set_worker_id(w);
        for (const auto& id : ids) hb.add_lease_ids(id);
        v1::HeartbeatReply hr;
        EXPECT_TRUE(c_->heartbeat(hb, &hr).ok());
        return {hr.revoked_lease_ids().begin(), hr.revoked_lease_ids().end()};
    }
};

TEST_F(LeaseBatchTest, OneCallLeasesSeveralUnitsInPassMajorOrder) {
    start();
    std::string job = submit(0, 3, 1);  // 2 tiles x 3 passes
    std::string w = worker("w", 2);     // holds every unit at once
    auto got = units(leaseMany(w, 4));
    ASSERT_EQ(got.size(), 4u);
    std::set<std::string> ids;
    for (uint32_t i = 0; i < got.size(); ++i) {
        EXPECT_EQ(got[i].unit().unit(), i);
        EXPECT_EQ(got[i].unit().job_id(), job);
        EXPECT_GT(got[i].deadline_unix(), 0);
        ids.insert(got[i].lease_id());
    }
    EXPECT_EQ(ids.size(), 4u) << "each unit has a lease of its own";
    EXPECT_EQ(info(job).units_leased(), 4u);
    // A worker that predates max_units (0): one unit, as before.
    auto one = units(leaseMany(w, 0));
    ASSERT_EQ(one.size(), 1u);
    EXPECT_EQ(one[0].unit().unit(), 4u);
    // Fewer pending than asked: what there is.
    auto rest = units(leaseMany(w, 10));
    ASSERT_EQ(rest.size(), 1u);
    rest.insert(rest.begin(), one[0]);
    EXPECT_FALSE(leaseMany(w, 10).has_work());
    for (auto* v : {&got, &rest})
        for (auto& l : *v) EXPECT_TRUE(complete(w, l, 0.25f).merged());
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 0.25f);
}

TEST_F(LeaseBatchTest, EveryUnitOfAnExpiredBatchIsRequeued) {
    start(100ms);
    std::string job = submit(0, 2, 1);  // 4 units
    std::string slow = worker("slow"), other = worker("other");
    auto batch = units(leaseMany(slow, 3));
    ASSERT_EQ(batch.size(), 3u);
    std::this_thread::sleep_for(150ms);
    c_->expireLeases();
    std::vector<std::string> ids;
    for (auto& l : batch) ids.push_back(l.lease_id());
    EXPECT_EQ(revoked(slow, ids).size(), 3u);
    EXPECT_EQ(info(job).units_leased(), 0u);
    // All three come back, first of all, before the unit never leased.
    auto again = units(leaseMany(other, 4));
    ASSERT_EQ(again.size(), 4u);
    for (uint32_t i = 0; i < 3; ++i) EXPECT_EQ(again[i].unit().unit(), batch[i].unit().unit());
    for (auto& l : again) EXPECT_TRUE(complete(other, l, 1.0f).merged());
    for (auto& l : batch) EXPECT_FALSE(complete(slow, l, 5.0f).merged());
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(j.duplicates_dropped(), 3u);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 1.0f);
}

TEST_F(LeaseBatchTest, CompleteWorkReplyCarriesTheNextLeases) {
    start();
    std::string job = submit(0, 2, 1);  // 4 units
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(l.lease_id());
    r.set_tile_exr(tileFor(l.unit(), 2.0f));
    r.set_want_units(2);
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_TRUE(rep.merged());
    auto next = units(rep.next());
    ASSERT_EQ(next.size(), 2u);
    EXPECT_EQ(next[0].unit().unit(), 1u);
    EXPECT_EQ(next[1].unit().unit(), 2u);
    // Valid leases of this worker: renewed by its heartbeat, completed by it alone.
    EXPECT_TRUE(revoked(w, {next[0].lease_id(), next[1].lease_id()}).empty());
    std::string intruder = worker("intruder");
    v1::CompleteWorkRequest steal;
    steal.set_worker_id(intruder);
    steal.set_lease_id(next[0].lease_id());
    steal.set_tile_exr(tileFor(next[0].unit(), 9.0f));
    steal.set_want_units(1);
    v1::CompleteWorkReply stolen;
    EXPECT_EQ(c_->complete(steal, &stolen).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_FALSE(stolen.next().has_work()) << "a refused result gets no units";
    EXPECT_EQ(info(job).units_leased(), 2u);
    // The same result again (a retry whose first reply was lost): nothing merged twice.
    v1::CompleteWorkReply dup;
    r.set_want_units(0);
    ASSERT_TRUE(c_->complete(r, &dup).ok());
    EXPECT_FALSE(dup.merged());
    EXPECT_FALSE(dup.next().has_work()) << "no units asked, none given";
    for (auto& n : next) EXPECT_TRUE(complete(w, n, 2.0f).merged());
    // The last unit: the reply of the one before carries it, then nothing is left.
    v1::LeaseWorkReply last;
    ASSERT_TRUE(lease(w, &last));
    r.set_lease_id(last.lease_id());
    r.set_tile_exr(tileFor(last.unit(), 2.0f));
    r.set_want_units(4);
    v1::CompleteWorkReply end;
    ASSERT_TRUE(c_->complete(r, &end).ok());
    EXPECT_TRUE(end.merged());
    EXPECT_FALSE(end.next().has_work());
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 2.0f);
}

TEST_F(LeaseBatchTest, AFailureGivesBackTheOtherUnitsWithoutCountingThem) {
    start();
    std::string job = submit(0, 2, 1);  // 4 units
    std::string w = worker("w"), other = worker("other");
    auto batch = units(leaseMany(w, 3));
    ASSERT_EQ(batch.size(), 3u);
    auto theirs = units(leaseMany(other, 1));
    ASSERT_EQ(theirs.size(), 1u);
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(batch[0].lease_id());
    r.set_error("scene does not load");
    r.add_release_lease_ids(batch[1].lease_id());
    r.add_release_lease_ids(batch[2].lease_id());
    r.add_release_lease_ids(theirs[0].lease_id());  // not its own: ignored
    r.add_release_lease_ids("l-no-such-lease");
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_FALSE(rep.merged());
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.failed_attempts(), 1u) << "given-back units are no failed attempts";
    EXPECT_EQ(j.units_leased(), 1u);
    EXPECT_EQ(revoked(w, {batch[1].lease_id(), batch[2].lease_id()}).size(), 2u);
    EXPECT_TRUE(revoked(other, {theirs[0].lease_id()}).empty());
    EXPECT_TRUE(complete(other, theirs[0], 1.0f).merged());
    // The failed unit and the two given back are pending again, the failed one first.
    auto again = units(leaseMany(other, 4));
    ASSERT_EQ(again.size(), 3u);
    EXPECT_EQ(again[0].unit().unit(), batch[0].unit().unit());
    for (auto& l : again) EXPECT_TRUE(complete(other, l, 1.0f).merged());
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    // A late result for a unit given back is dropped.
    EXPECT_FALSE(complete(w, batch[1], 3.0f).merged());
}

TEST_F(LeaseBatchTest, AWorkerHoldsAtMostTheBoundHoweverManyItAsksFor) {
    start();
    submit(0, 2048, 1);                    // 2 tiles x 2048 passes
    std::string w = worker("w", 1 << 20);  // as many threads as it likes: the cap holds
    std::vector<std::string> held;
    for (int call = 0; call < 10; ++call) {
        auto got = units(leaseMany(w, 1u << 30));
        EXPECT_LE(got.size(), Coordinator::kMaxUnitsPerCall);
        for (auto& l : got) held.push_back(l.lease_id());
    }
    EXPECT_EQ(held.size(), Coordinator::kMaxLeasesPerWorker);
    // The bound holds for the units a result's reply carries too.
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(held.back());
    r.set_error("give one back");
    r.set_want_units(100);
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_EQ(units(rep.next()).size(), 1u);
    held.back() = rep.next().lease_id();
    // Another worker still gets units, and one heartbeat renews all of this one's.
    EXPECT_TRUE(leaseMany(worker("other"), 1).has_work());
    EXPECT_TRUE(revoked(w, held).empty());
}

}  // namespace
