// Several results per CompleteWork: each is checked, recorded and answered as if it came
// alone, the sound ones share one journal sync, and the call succeeds even when some of its
// results are refused.
#include <gtest/gtest.h>

#include "coordinator_fixture.h"
#include "journal.h"

using namespace tessera;
using namespace tessera::coord;
using namespace std::chrono_literals;
using tessera::coord::testing::CoordinatorTest;

namespace {

class ResultBatchTest : public CoordinatorTest {
protected:
    // The units of one LeaseWork call for up to `n`, as single-lease replies.
    std::vector<v1::LeaseWorkReply> leaseUnits(const std::string& w, uint32_t n) {
        v1::LeaseWorkReply r;
        EXPECT_TRUE(c_->lease(w, 0ms, &r, n).ok());
        return splitUnits(r);
    }
    static void addTile(v1::CompleteWorkRequest* r, const v1::LeaseWorkReply& l, float v) {
        v1::UnitResult* u = r->add_more_results();
        u->set_lease_id(l.lease_id());
        u->set_tile_exr(tileFor(l.unit(), v));
        u->set_render_seconds(0.01);
    }
    static v1::CompleteWorkRequest first(const std::string& w, const v1::LeaseWorkReply& l,
                                         float v) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(tileFor(l.unit(), v));
        r.set_render_seconds(0.01);
        return r;
    }
};

TEST_F(ResultBatchTest, RegistrationAnnouncesHowManyResultsACallMayCarry) {
    start();
    v1::RegisterWorkerRequest r;
    r.set_name("w");
    v1::RegisterWorkerReply rep;
    ASSERT_TRUE(c_->registerWorker(r, &rep).ok());
    EXPECT_EQ(rep.max_results_per_call(), Coordinator::kMaxResultsPerCall);
    EXPECT_GT(rep.max_results_per_call(), 1u);
}

TEST_F(ResultBatchTest, OneCallMergesEveryResultWithOneJournalSync) {
    start();
    std::string job = submit(0, 3, 1);  // 2 tiles x 3 passes
    std::string w = worker("w", 2);     // holds every unit at once
    auto got = leaseUnits(w, 6);
    ASSERT_EQ(got.size(), 6u);
    v1::CompleteWorkRequest r = first(w, got[0], 3.0f);
    for (size_t i = 1; i < got.size(); ++i) addTile(&r, got[i], 3.0f);
    const uint64_t syncs = Journal::totalSyncs();
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_EQ(Journal::totalSyncs() - syncs, 1u) << "one sync covers the call's records";
    EXPECT_TRUE(rep.merged());
    ASSERT_EQ(rep.outcomes_size(), 6);
    for (const v1::UnitOutcome& o : rep.outcomes()) {
        EXPECT_EQ(o.code(), 0) << o.note();
        EXPECT_TRUE(o.merged()) << o.note();
    }
    v1::JobInfo i = info(job);
    EXPECT_EQ(i.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(i.units_done(), 6u);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 3.0f);
}

TEST_F(ResultBatchTest, EachResultIsAnsweredAsIfItCameAlone) {
    start();
    std::string job = submit(0, 4, 1);  // 2 tiles x 4 passes
    std::string w = worker("w"), other = worker("other");
    auto mine = leaseUnits(w, 3);
    auto theirs = leaseUnits(other, 1);
    ASSERT_EQ(mine.size(), 3u);
    ASSERT_EQ(theirs.size(), 1u);
    // A result already merged by an earlier call.
    ASSERT_TRUE(complete(w, mine[0], 1.0f).merged());

    v1::CompleteWorkRequest r = first(w, mine[1], 1.0f);  // sound
    v1::UnitResult* u = r.add_more_results();             // unknown lease
    u->set_lease_id("no-such-lease");
    u->set_tile_exr(tileFor(mine[1].unit(), 1.0f));
    addTile(&r, theirs[0], 1.0f);  // another worker's lease
    addTile(&r, mine[0], 1.0f);    // merged already
    u = r.add_more_results();      // a failure
    u->set_lease_id(mine[2].lease_id());
    u->set_error("scene did not load");
    r.set_want_units(1);
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok()) << "refusing some results fails none of the others";
    ASSERT_EQ(rep.outcomes_size(), 5);
    EXPECT_EQ(rep.outcomes(0).code(), 0);
    EXPECT_TRUE(rep.outcomes(0).merged());
    EXPECT_EQ(rep.outcomes(1).code(), int(grpc::StatusCode::NOT_FOUND));
    EXPECT_EQ(rep.outcomes(2).code(), int(grpc::StatusCode::PERMISSION_DENIED));
    EXPECT_EQ(rep.outcomes(3).code(), 0);
    EXPECT_FALSE(rep.outcomes(3).merged());
    EXPECT_EQ(rep.outcomes(4).code(), 0);
    EXPECT_FALSE(rep.outcomes(4).merged());
    EXPECT_EQ(rep.outcomes(4).note(), "failure recorded");
    EXPECT_TRUE(rep.next().has_work()) << "the call's want_units is served";
    v1::JobInfo i = info(job);
    EXPECT_EQ(i.units_done(), 2u);
    EXPECT_EQ(i.failed_attempts(), 1u);
    // The other worker's unit is still its own to complete.
    EXPECT_TRUE(complete(other, theirs[0], 1.0f).merged());
}

TEST_F(ResultBatchTest, ABadTileFailsItsOwnUnitOnly) {
    start();
    std::string job = submit(0, 2, 1);  // 2 tiles x 2 passes
    std::string w = worker("w");
    auto got = leaseUnits(w, 2);
    ASSERT_EQ(got.size(), 2u);
    v1::CompleteWorkRequest r = first(w, got[0], 2.0f);
    v1::LeaseWorkReply wrong = got[1];
    wrong.mutable_unit()->set_sample_end(wrong.unit().sample_end() + 1);  // not its range
    addTile(&r, wrong, 2.0f);
    r.mutable_more_results(0)->set_lease_id(got[1].lease_id());
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    ASSERT_EQ(rep.outcomes_size(), 2);
    EXPECT_TRUE(rep.outcomes(0).merged());
    EXPECT_FALSE(rep.outcomes(1).merged());
    EXPECT_EQ(rep.outcomes(1).code(), 0) << "a bad tile is a failed attempt, not a refusal";
    v1::JobInfo i = info(job);
    EXPECT_EQ(i.units_done(), 1u);
    EXPECT_EQ(i.failed_attempts(), 1u);
    v1::LeaseWorkReply again;
    ASSERT_TRUE(lease(w, &again));
    EXPECT_EQ(again.unit().unit(), got[1].unit().unit()) << "the bad tile's unit is queued again";
}

TEST_F(ResultBatchTest, TheSameLeaseTwiceInOneCallMergesOnce) {
    start();
    std::string job = submit(0, 1, 1);  // 2 tiles x 1 pass
    std::string w = worker("w");
    auto got = leaseUnits(w, 2);
    ASSERT_EQ(got.size(), 2u);
    v1::CompleteWorkRequest r = first(w, got[0], 5.0f);
    addTile(&r, got[0], 7.0f);
    addTile(&r, got[1], 5.0f);
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    ASSERT_EQ(rep.outcomes_size(), 3);
    EXPECT_TRUE(rep.outcomes(0).merged());
    EXPECT_FALSE(rep.outcomes(1).merged()) << rep.outcomes(1).note();
    EXPECT_TRUE(rep.outcomes(2).merged());
    v1::JobInfo i = info(job);
    EXPECT_EQ(i.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(i.units_leased(), 0u);
    EXPECT_EQ(i.duplicates_dropped(), 1u);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 5.0f) << "the repeated result was merged";
}

TEST_F(ResultBatchTest, ACallWithTooManyResultsIsRefusedWhole) {
    start();
    submit(0, 2, 1);
    std::string w = worker("w");
    auto got = leaseUnits(w, 1);
    ASSERT_EQ(got.size(), 1u);
    v1::CompleteWorkRequest r = first(w, got[0], 1.0f);
    for (uint32_t k = 0; k < Coordinator::kMaxResultsPerCall; ++k) {
        v1::UnitResult* u = r.add_more_results();
        u->set_lease_id("x");
        u->set_error("e");
    }
    v1::CompleteWorkReply rep;
    EXPECT_EQ(c_->complete(r, &rep).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    // Nothing of it was taken: the first result still merges.
    r.clear_more_results();
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_TRUE(rep.merged());
}

}  // namespace
