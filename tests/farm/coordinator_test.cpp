// The coordinator's scheduling, leases and merge, driven in-process with synthetic tiles (no
// renderer): pass-major order, priorities and fairness, exactly-once merge, late results,
// retries, the blocklist, cancel, and a merge that equals a direct accumulation.
#include <gtest/gtest.h>

#include <filesystem>
#include <thread>

#include "coordinator_fixture.h"
#include "tessera/digest.h"
#include "tessera/weighted_tile.h"

using namespace tessera;
using namespace tessera::coord;
using namespace std::chrono_literals;
using tessera::coord::testing::CoordinatorTest;

namespace {

TEST_F(CoordinatorTest, HandsOutPassMajor) {
    start();
    std::string job = submit(0, 3, 1);
    std::string w = worker("w", 4);  // holds every unit at once
    std::vector<std::pair<uint32_t, uint32_t>> order;
    v1::LeaseWorkReply l;
    while (lease(w, &l)) order.emplace_back(l.unit().pass(), l.unit().tile_index());
    std::vector<std::pair<uint32_t, uint32_t>> want{{0, 0}, {0, 1}, {1, 0}, {1, 1}, {2, 0}, {2, 1}};
    EXPECT_EQ(order, want);
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_RUNNING);
}

TEST_F(CoordinatorTest, HigherPriorityFirstAndEqualPrioritiesShare) {
    start();
    std::string a = submit(0), b = submit(0), hi = submit(5);
    std::string w = worker("w", 4);  // holds every unit at once
    v1::LeaseWorkReply l;
    for (int i = 0; i < 8; ++i) {  // hi has 2 tiles x 4 passes
        ASSERT_TRUE(lease(w, &l));
        EXPECT_EQ(l.unit().job_id(), hi);
    }
    int fromA = 0, fromB = 0;
    for (int i = 0; i < 8; ++i) {
        ASSERT_TRUE(lease(w, &l));
        (l.unit().job_id() == a ? fromA : fromB)++;
    }
    EXPECT_EQ(fromA, 4);
    EXPECT_EQ(fromB, 4);
}

TEST_F(CoordinatorTest, MergesEachUnitOnceAndDropsDuplicates) {
    start();
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    std::vector<v1::LeaseWorkReply> ls(4);
    for (auto& l : ls) ASSERT_TRUE(lease(w, &l));
    for (auto& l : ls) EXPECT_TRUE(complete(w, l, 0.5f).merged());
    // The same lease again: idempotent, nothing merged.
    EXPECT_FALSE(complete(w, ls[0], 100.0f).merged());
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(j.units_done(), 4u);
    EXPECT_EQ(j.spp_reached(), 2u);
    std::string exr;
    uint64_t spp = 0;
    bool final = false;
    ASSERT_TRUE(c_->result(job, false, v1::RESULT_FORMAT_EXR, &exr, &spp, &final).ok());
    EXPECT_TRUE(final);
    Metadata meta;
    Image img = readExr((dir_ / "results" / (job + ".exr")).string(), &meta);
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 0.5f);
    EXPECT_EQ(meta["tessera.spp"], "2");
    EXPECT_EQ(meta["tessera.integrator"], "test");
}

TEST_F(CoordinatorTest, ARenderTimeEndsAtTheLastMergeNotAfterTheResultIsWritten) {
    start();
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    while (lease(w, &l)) ASSERT_TRUE(complete(w, l, 0.5f).merged());
    const v1::JobInfo j = info(job);
    ASSERT_EQ(j.state(), v1::JOB_STATE_DONE);
    // The header was made before the files were written, the record after: one time.
    Metadata meta;
    readExr((dir_ / "results" / (job + ".exr")).string(), &meta);
    ASSERT_TRUE(meta.count("tessera.renderSeconds"));
    EXPECT_EQ(std::stod(meta.at("tessera.renderSeconds")), j.render_seconds());
}

TEST_F(CoordinatorTest, EndedLeasesAreRememberedOnlyUpToTheBound) {
    maxEndedLeases_ = 3;
    start();
    submit(0, 4, 1);                 // 8 units
    std::string w = worker("w", 4);  // holds every unit at once
    std::vector<v1::LeaseWorkReply> ls(8);
    for (auto& l : ls) ASSERT_TRUE(lease(w, &l));
    for (auto& l : ls) EXPECT_TRUE(complete(w, l, 0.5f).merged());
    // The latest ended leases are answered precisely; the oldest are forgotten (unknown), so
    // the table does not grow with every lease the coordinator ever handed out.
    v1::CompleteWorkReply again = complete(w, ls[7], 1.0f);
    EXPECT_FALSE(again.merged());
    EXPECT_EQ(again.note(), "lease already completed");
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(ls[0].lease_id());
    r.set_tile_exr(tileFor(ls[0].unit(), 1.0f));
    v1::CompleteWorkReply rep;
    EXPECT_EQ(c_->complete(r, &rep).error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(c_->metrics().leasesActive, 0u);
}

TEST_F(CoordinatorTest, ExpiredLeaseIsRequeuedAndItsLateResultDropped) {
    start(100ms);
    std::string job = submit(0, 1, 1);
    std::string slow = worker("slow"), fast = worker("fast");
    v1::LeaseWorkReply s, f1, f2;
    ASSERT_TRUE(lease(slow, &s));
    std::this_thread::sleep_for(150ms);
    c_->expireLeases();
    // The heartbeat tells the slow worker its lease is gone.
    v1::HeartbeatRequest hb;
    hb.set_worker_id(slow);
    hb.add_lease_ids(s.lease_id());
    v1::HeartbeatReply hr;
    ASSERT_TRUE(c_->heartbeat(hb, &hr).ok());
    ASSERT_EQ(hr.revoked_lease_ids_size(), 1);
    ASSERT_TRUE(lease(fast, &f1));
    ASSERT_TRUE(lease(fast, &f2));
    EXPECT_EQ(f1.unit().unit(), s.unit().unit());  // the requeued unit comes first
    EXPECT_TRUE(complete(fast, f1, 1.0f).merged());
    EXPECT_TRUE(complete(fast, f2, 1.0f).merged());
    EXPECT_FALSE(complete(slow, s, 7.0f).merged());
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(j.duplicates_dropped(), 1u);
    Image img = readExr((dir_ / "results" / (job + ".exr")).string());
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 1.0f);
}

TEST_F(CoordinatorTest, HeartbeatsKeepALeaseAlive) {
    start(1000ms);  // generous: a loaded machine may oversleep by hundreds of ms
    submit(0, 1, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    for (int i = 0; i < 6; ++i) {
        std::this_thread::sleep_for(300ms);  // 6 x 300 ms outlives the TTL
        v1::HeartbeatRequest hb;
        hb.set_worker_id(w);
        hb.add_lease_ids(l.lease_id());
        v1::HeartbeatReply hr;
        ASSERT_TRUE(c_->heartbeat(hb, &hr).ok());
        ASSERT_EQ(hr.revoked_lease_ids_size(), 0) << "after " << i;
    }
    EXPECT_TRUE(complete(w, l, 1.0f).merged());
}

TEST_F(CoordinatorTest, AResultCarriesTheHeartbeatOfTheWorkersOtherLeases) {
    start(1000ms);  // generous: a loaded machine may oversleep by hundreds of ms
    submit(0, 16, 1);
    v1::RegisterWorkerRequest reg;
    reg.set_name("w");
    reg.set_threads(4);
    v1::RegisterWorkerReply registered;
    ASSERT_TRUE(c_->registerWorker(reg, &registered).ok());
    EXPECT_TRUE(registered.heartbeat_in_results());
    const std::string w = registered.worker_id(), other = worker("other");
    v1::LeaseWorkReply kept, unnamed, theirs;
    ASSERT_TRUE(lease(w, &kept));
    ASSERT_TRUE(lease(w, &unnamed));
    ASSERT_TRUE(lease(other, &theirs));
    for (int i = 0; i < 6; ++i) {
        std::this_thread::sleep_for(300ms);  // 6 x 300 ms outlives the TTL
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(tileFor(l.unit(), 1.0f));
        r.mutable_heartbeat()->set_worker_id("ignored");
        r.mutable_heartbeat()->add_lease_ids(kept.lease_id());
        r.mutable_heartbeat()->add_lease_ids(theirs.lease_id());  // not w's: revoked for w
        v1::CompleteWorkReply rep;
        ASSERT_TRUE(c_->complete(r, &rep).ok());
        EXPECT_TRUE(rep.merged()) << rep.note();
        ASSERT_TRUE(rep.has_heartbeat());
        ASSERT_EQ(rep.heartbeat().revoked_lease_ids_size(), 1) << "after " << i;
        EXPECT_EQ(rep.heartbeat().revoked_lease_ids(0), theirs.lease_id());
        c_->expireLeases();
    }
    EXPECT_TRUE(complete(w, kept, 1.0f).merged()) << "the results' heartbeats did not renew it";
    EXPECT_FALSE(complete(w, unnamed, 1.0f).merged()) << "a lease no heartbeat named lived on";
    // A result without a heartbeat has no answer to one.
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_FALSE(complete(w, l, 1.0f).has_heartbeat());
}

TEST_F(CoordinatorTest, UnitFailingThreeTimesFailsTheJobWithTheWorkersMessage) {
    start();
    std::string job = submit(0, 1, 1);
    std::string a = worker("a"), b = worker("b"), c = worker("c");
    v1::LeaseWorkReply l;
    for (const std::string* w : {&a, &b, &c}) {
        ASSERT_TRUE(lease(*w, &l));
        EXPECT_EQ(l.unit().unit(), 0u);  // the failed unit is retried first
        fail(*w, l, "out of memory on " + *w);
    }
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
    EXPECT_NE(j.error().find("failed 3 times"), std::string::npos) << j.error();
    EXPECT_NE(j.error().find("out of memory on " + c), std::string::npos) << j.error();
    EXPECT_FALSE(lease(a, &l));
}

TEST_F(CoordinatorTest, WorkerFailingThreeUnitsOfAJobIsBlocklisted) {
    start();
    std::string job = submit(0, 4, 1);  // 8 units
    std::string bad = worker("bad"), good = worker("good");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(lease(bad, &l));
        fail(bad, l, "broken GPU");
        // Let a healthy worker take the failed unit so that no unit reaches its own limit.
        ASSERT_TRUE(lease(good, &l));
        EXPECT_TRUE(complete(good, l, 1.0f).merged());
    }
    EXPECT_FALSE(lease(bad, &l)) << "a blocklisted worker got a unit of the job";
    std::string other = submit(0, 1, 1);
    ASSERT_TRUE(lease(bad, &l));  // other jobs still go to it
    EXPECT_EQ(l.unit().job_id(), other);
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_RUNNING);
}

TEST_F(CoordinatorTest, AJobNoWorkerMayTakeAnyMoreFailsInsteadOfWaiting) {
    start();
    std::string job = submit(0, 4, 1);  // 8 units
    std::string only = worker("only"), drained = worker("drained");
    std::vector<v1::WorkerInfo> modes;
    ASSERT_TRUE(c_->setWorkerMode("drained", v1::WORKER_MODE_DRAIN, &modes).ok());
    // Three failures spread over three units: no unit reaches its limit, but the only
    // worker that takes work is blocklisted.
    v1::LeaseWorkReply l1, l2, l3;
    ASSERT_TRUE(lease(only, &l1));
    ASSERT_TRUE(lease(only, &l2));
    ASSERT_TRUE(lease(only, &l3));
    fail(only, l1, "scene does not load");
    fail(only, l2, "scene does not load");
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_RUNNING);
    fail(only, l3, "scene does not load");
    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
    EXPECT_NE(j.error().find("every online worker is blocklisted"), std::string::npos) << j.error();
    EXPECT_NE(j.error().find("scene does not load"), std::string::npos) << j.error();
    EXPECT_EQ(j.failed_attempts(), 3u);
}

TEST_F(CoordinatorTest, CancelRevokesLeases) {
    start();
    std::string job = submit(0, 4, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    v1::JobState st;
    ASSERT_TRUE(c_->cancel(job, &st).ok());
    EXPECT_EQ(st, v1::JOB_STATE_CANCELLED);
    v1::HeartbeatRequest hb;
    hb.set_worker_id(w);
    hb.add_lease_ids(l.lease_id());
    v1::HeartbeatReply hr;
    ASSERT_TRUE(c_->heartbeat(hb, &hr).ok());
    EXPECT_EQ(hr.revoked_lease_ids_size(), 1);
    EXPECT_FALSE(complete(w, l, 1.0f).merged());
    EXPECT_FALSE(lease(w, &l));
    EXPECT_EQ(info(job).units_done(), 0u);
}

TEST_F(CoordinatorTest, RejectsBadTilesAndBadSubmissions) {
    start();
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l1, l2;
    ASSERT_TRUE(lease(w, &l1));
    ASSERT_TRUE(lease(w, &l2));
    // The tile of another unit is not accepted for this lease.
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(l1.lease_id());
    r.set_tile_exr(tileFor(l2.unit(), 1.0f));
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_FALSE(rep.merged());
    r.set_lease_id(l2.lease_id());
    r.set_tile_exr("not an EXR");
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_FALSE(rep.merged());
    EXPECT_EQ(info(job).failed_attempts(), 2u);

    v1::JobSpec s;
    std::string id;
    EXPECT_EQ(c_->submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    s.set_width(8);
    s.set_height(8);
    s.set_spp(1);
    s.mutable_manifest()->mutable_scene()->set_path("../scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
    EXPECT_EQ(c_->submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(digestOf("absent"));
    EXPECT_EQ(c_->submit(s, &id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(CoordinatorTest, PartialResultWhileRunning) {
    start();
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    complete(w, l, 2.0f);
    std::string bytes;
    uint64_t spp = 0;
    bool final = true;
    EXPECT_FALSE(c_->result(job, false, v1::RESULT_FORMAT_EXR, &bytes, &spp, &final).ok());
    ASSERT_TRUE(c_->result(job, true, v1::RESULT_FORMAT_EXR, &bytes, &spp, &final).ok());
    EXPECT_FALSE(final);
    EXPECT_EQ(spp, 0u);  // pass 0 is not complete yet (1 of 2 tiles)
    EXPECT_GT(bytes.size(), 100u);
    ASSERT_TRUE(c_->result(job, true, v1::RESULT_FORMAT_PNG, &bytes, &spp, &final).ok());
    EXPECT_EQ(bytes.substr(1, 3), "PNG");
}

}  // namespace

namespace {

TEST_F(CoordinatorTest, HugeJobsAndOversizedTilesAreRefusedBeforeAllocating) {
    start();
    // 16384² in 1-pixel tiles: 268 M tiles, refused from the memory they would take.
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
    s.set_width(16384);
    s.set_height(16384);
    s.set_spp(1);
    s.set_tile_size(1);
    std::string id;
    grpc::Status st = c_->submit(s, &id);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("--max-job-memory"), std::string::npos) << st.error_message();
    // Small images in many passes: refused from the unit count.
    s.set_width(64);
    s.set_height(64);
    s.set_tile_size(1);
    s.set_spp(1024);
    s.set_pass_spp(1);
    st = c_->submit(s, &id);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("units"), std::string::npos) << st.error_message();

    // A result whose window reaches far beyond its unit's tile is a failed attempt.
    std::string job = submit(0, 2, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    WeightedTile t;
    t.allocate(Rect{0, 0, 64, 32}, 0, 64, 32);  // the whole image, not tile (0..32)
    t.sampleBegin = l.unit().sample_begin();
    t.sampleEnd = l.unit().sample_end();
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(l.lease_id());
    r.set_tile_exr(encodeTileExr(t));
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(c_->complete(r, &rep).ok());
    EXPECT_FALSE(rep.merged());
    EXPECT_NE(rep.note().find("data window"), std::string::npos) << rep.note();
    EXPECT_EQ(info(job).failed_attempts(), 1u);
}

// ---- Unit sizing (--unit-seconds) ----------------------------------------------------

TEST(UnitSizing, PassesLastAboutTheTargetWithinTheirBounds) {
    // 64 spp, 100 tiles of 32x32, one worker at 1024 samples per second: one spp of a tile
    // takes 1 s, so a 10 s unit is 10 spp.
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 10.0, 1), 10u);
    // Unknown rate, or sizing off: the default split (about 8 passes).
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 0, 10.0, 1), 8u);
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 0.0, 1), 8u);
    // Never finer than the default split.
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 1.0, 1), 8u);
    // At least four passes: the error estimate and the convergence log need them.
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 1000.0, 1), 16u);
    EXPECT_EQ(passSppForUnitTime(65, 1024, 100, 1024, 1000.0, 1), 16u);  // 5 passes: 4x16+1
    // Two units per online worker: 100 tiles and 400 workers need 8 passes.
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 1000.0, 400), 8u);
    EXPECT_EQ(passSppForUnitTime(128, 1024, 100, 1024, 1000.0, 300), 21u);  // 6x21+2
    // ...unless that would be finer than the default split.
    EXPECT_EQ(passSppForUnitTime(64, 1024, 100, 1024, 1000.0, 100000), 8u);
    // One sample per pixel cannot be split.
    EXPECT_EQ(passSppForUnitTime(1, 1024, 100, 1024, 1000.0, 1), 1u);
}

TEST(UnitSizing, TilesLeftToTheCoordinatorGrowWhileUnitsStayShortAndPassesSpreadOverTheFarm) {
    // 256x256 at 4 spp a pass, one 32x32 unit in 3.6 ms: 1.14 M samples per second.
    const double rate = 32.0 * 32.0 * 4.0 / 0.0036;
    // Two threads online: a pass keeps 8 units, so 64 (16 tiles), not 128 (4 tiles).
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 3.0, 2), 64);
    // One thread: 128, the largest.
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 3.0, 1), 128);
    EXPECT_EQ(tileSizeForUnitTime(4096, 4096, 4, rate, 3.0, 1), 128);
    // Slow units stay: a 64x64 unit would last 4 x 3.6 ms > 10 ms.
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 0.010, 1), 32);
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 0.015, 1), 64);
    // A large farm on a small image, no rate, sizing off: the default.
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 3.0, 1000), 32);
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, 0, 3.0, 1), 32);
    EXPECT_EQ(tileSizeForUnitTime(256, 256, 4, rate, 0, 1), 32);
}

TEST_F(CoordinatorTest, TilesLeftToTheCoordinatorAreSizedByMeasuredRenderTimes) {
    unitSeconds_ = 1.0;
    start();
    auto spec = [&](int tile) {
        v1::JobSpec s;
        s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
        s.set_width(256);
        s.set_height(128);
        s.set_spp(64);
        s.set_tile_size(tile);
        s.set_integrator_name("test");
        return s;
    };
    auto submitSpec = [&](const v1::JobSpec& s) {
        std::string id;
        grpc::Status st = c_->submit(s, &id);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    };
    // Nothing measured yet: 32x32 tiles, 8 passes.
    const std::string first = submitSpec(spec(0));
    EXPECT_EQ(info(first).tile_size(), 32);
    EXPECT_EQ(info(first).tiles(), 32u);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    // 32x32 x 8 spp in 1 ms: 8.2 M samples per second.
    while (lease(w, &l)) EXPECT_TRUE(complete(w, l, 0.25f, 0.001).merged());
    ASSERT_EQ(info(first).state(), v1::JOB_STATE_DONE);
    // Again: four passes of 16 spp, and tiles of 64 (8 of them: four per pass for the one
    // thread online, which 128 would not leave).
    const std::string second = submitSpec(spec(0));
    EXPECT_EQ(info(second).tile_size(), 64);
    EXPECT_EQ(info(second).tiles(), 8u);
    EXPECT_EQ(info(second).passes(), 4u);
    // A tile size the client chose is kept.
    const std::string chosen = submitSpec(spec(32));
    EXPECT_EQ(info(chosen).tile_size(), 32);
    while (lease(w, &l)) EXPECT_TRUE(complete(w, l, 0.25f, 0.004).merged());
    ASSERT_EQ(info(second).state(), v1::JOB_STATE_DONE);
    Image img = readExr((dir_ / "results" / (second + ".exr")).string());
    ASSERT_EQ(img.rgb.size(), size_t(256 * 128 * 3));
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 0.25f);
}

TEST_F(CoordinatorTest, JobsWithoutPassSppGetUnitsSizedByMeasuredRenderTimes) {
    unitSeconds_ = 0.01;
    start();
    // Nothing measured yet: the default split of 64 spp, 8 passes.
    std::string first = submit(0, 64, 0);
    EXPECT_EQ(info(first).passes(), 8u);
    // Its units (32x32 tiles, 8 spp) take 8192 samples / 0.008 s = 1.024 M samples/s.
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    while (lease(w, &l)) EXPECT_TRUE(complete(w, l, 0.25f, 0.008).merged());
    EXPECT_EQ(info(first).state(), v1::JOB_STATE_DONE);
    // The same scene again: 0.01 s at that rate is 10 spp per 32x32 unit, 7 passes.
    std::string second = submit(0, 64, 0);
    EXPECT_EQ(info(second).passes(), 7u);
    // An explicit pass size is kept.
    std::string explicitPasses = submit(0, 64, 4);
    EXPECT_EQ(info(explicitPasses).passes(), 16u);
    // Every sample of the coarser job still counts once: the image of a uniform 0.25.
    while (lease(w, &l)) EXPECT_TRUE(complete(w, l, 0.25f, 0.01).merged());
    v1::JobInfo j = info(second);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(j.units_done(), 2u * 7u);
    Image img = readExr((dir_ / "results" / (second + ".exr")).string());
    ASSERT_EQ(img.rgb.size(), size_t(64 * 32 * 3));
    for (float v : img.rgb) ASSERT_FLOAT_EQ(v, 0.25f);
}

TEST_F(CoordinatorTest, UnitSizingOffKeepsTheDefaultSplit) {
    unitSeconds_ = 0;
    start();
    std::string first = submit(0, 64, 0);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    while (lease(w, &l)) EXPECT_TRUE(complete(w, l, 0.25f, 0.008).merged());
    EXPECT_EQ(info(submit(0, 64, 0)).passes(), 8u);
}

}  // namespace
