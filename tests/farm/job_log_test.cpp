// A farm job's convergence log, in-process: the rows a job gets (one per merged unit on a
// small image, once every tile has a pass), the true error against a reference uploaded with the
// job, the workers' CPU seconds, and the log kept across a coordinator destroyed mid-job (as by
// kill -9) and a restart after the job ended.
#include "job_log.h"

#include <gtest/gtest.h>

#include <fstream>

#include "coordinator_fixture.h"
#include "tessera/convergence.h"
#include "tessera/farm/reference.h"
#include "tessera/image.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::CoordinatorTest;
using namespace std::chrono_literals;

namespace {

namespace fs = std::filesystem;

TEST(JobLog, StepIsAQuarterOfTheTilesAndBoundsTheRows) {
    EXPECT_EQ(JobLog::stepFor(2, 16), 1u);
    EXPECT_EQ(JobLog::stepFor(100, 400), 25u);    // 4 passes of 100 tiles: 16 rows
    EXPECT_EQ(JobLog::stepFor(4, 100000), 391u);  // many passes: about 256 rows
}

TEST(JobLog, ReopenKeepsTheRowsAndDropsATornLastLine) {
    const fs::path dir = "job-log-reopen";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path file = dir / "j.convergence.csv";
    ConvergenceMeta m;
    m.source = "farm";
    m.scene = "scene.xml";
    m.integrator = "test";
    JobLog log;
    log.open(file, m, 1);
    for (int i = 1; i <= 3; ++i) {
        ConvergenceRecord r;
        r.seconds = i;
        r.spp = i;
        r.samples = uint64_t(i) * 100;
        log.append(r, uint32_t(i));
    }
    log.close();
    { std::ofstream(file, std::ios::app) << "test,test,3,4.0,0,4"; }  // a crash mid-line
    log.open(file, m, 1, 3);
    ASSERT_EQ(log.rows().size(), 3u);
    EXPECT_FALSE(log.due(3, false, false));
    EXPECT_TRUE(log.due(4, false, false));
    ConvergenceRecord r;
    r.seconds = 5;
    log.append(r, 4);
    log.close();
    ConvergenceLog back = readConvergenceLog(file.string());
    ASSERT_EQ(back.records.size(), 4u);
    EXPECT_EQ(back.meta.source, "farm");
    for (size_t i = 0; i < 4; ++i) EXPECT_EQ(back.records[i].pass, i);
    EXPECT_EQ(back.records[3].seconds, 5.0);
    EXPECT_FALSE(fs::exists(file.string() + ".tmp"));
}

class FarmLog : public CoordinatorTest {
protected:
    static constexpr int kW = 64, kH = 32;
    static constexpr float kRef = 2.0f;
    void crashAndRestart() {
        c_.reset();
        start(10s, true);
    }
    // A job of 2 tiles x `spp` passes of 1 spp with a constant reference image.
    std::string submitWithReference(uint64_t spp) {
        Image ref(kW, kH);
        for (float& v : ref.rgb) v = kRef;
        const std::string bytes = farm::encodeReference(ref);
        refDigest_ = digestOf(bytes);
        c_->blobs().put(refDigest_, bytes);
        v1::JobSpec s;
        s.set_name("scene.xml");
        s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
        s.set_width(kW);
        s.set_height(kH);
        s.set_spp(spp);
        s.set_pass_spp(1);
        s.set_tile_size(32);
        s.set_integrator_name("test");
        *s.mutable_reference() = farm::toProto(refDigest_);
        s.set_reference_name("ref.exr");
        std::string id;
        grpc::Status st = c_->submit(s, &id);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    }
    // Units differ in value so that the estimate has a spread to measure; each reports half
    // a second of render time (no CPU seconds: the coordinator counts wall x threads).
    static float value(uint32_t unit) { return 1.5f + 0.5f * float(unit % 3); }
    void completeUnits(const std::string& w, int n) {
        v1::LeaseWorkReply l;
        for (int i = 0; i < n && lease(w, &l); ++i)
            ASSERT_TRUE(complete(w, l, value(l.unit().unit()), 0.5).merged());
    }
    ConvergenceLog fetchLog(const std::string& job) {
        std::string csv;
        grpc::Status st = c_->convergenceLog(job, &csv);
        EXPECT_TRUE(st.ok()) << st.error_message();
        const fs::path p = dir_ / "fetched.convergence.csv";
        std::ofstream(p, std::ios::binary) << csv;
        return readConvergenceLog(p.string());
    }
    Digest refDigest_;
};

TEST_F(FarmLog, RowsCarryTrueAndEstimatedErrorAndSurviveACrash) {
    start(10s, true);
    // 16 units, a row after each from the first pass complete on (unit 2): 15 rows.
    const std::string job = submitWithReference(8);
    // The reference is the coordinator's alone; the scene is for workers.
    EXPECT_FALSE(c_->workersMayFetch(refDigest_));
    EXPECT_TRUE(c_->workersMayFetch(scene_));
    std::string w = worker("w");
    completeUnits(w, 6);
    ConvergenceLog before = fetchLog(job);
    EXPECT_EQ(before.meta.source, "farm");
    EXPECT_EQ(before.meta.reference, "ref.exr");
    EXPECT_EQ(before.meta.image, job + ".exr");
    ASSERT_EQ(before.records.size(), 5u);
    std::vector<Coordinator::ConvergencePoint> pts;
    ASSERT_TRUE(c_->convergence(job, &pts).ok());
    EXPECT_EQ(pts.size(), 5u);  // every row has a true error

    crashAndRestart();
    ConvergenceLog resumed = fetchLog(job);
    ASSERT_EQ(resumed.records.size(), 5u);
    for (size_t i = 0; i < 5; ++i) {
        EXPECT_EQ(resumed.records[i].relMSE, before.records[i].relMSE);
        EXPECT_EQ(resumed.records[i].seconds, before.records[i].seconds);
    }
    w = worker("w2");
    completeUnits(w, 100);
    ASSERT_EQ(info(job).state(), v1::JOB_STATE_DONE);

    ConvergenceLog log = fetchLog(job);
    ASSERT_EQ(log.records.size(), 15u);
    for (size_t i = 0; i < log.records.size(); ++i) {
        const ConvergenceRecord& r = log.records[i];
        const size_t units = i + 2;  // merged when the row was written
        EXPECT_EQ(r.pass, i);
        EXPECT_TRUE(hasValue(r.relMSE)) << "row " << i;
        EXPECT_DOUBLE_EQ(r.cpuSeconds, 0.5 * double(units)) << "row " << i;
        EXPECT_EQ(r.samples, uint64_t(units) * 32 * 32);
        EXPECT_DOUBLE_EQ(r.sppMin, double(units / 2));
        if (i > 0) {
            EXPECT_GE(r.seconds, log.records[i - 1].seconds);
        }
        // Every pixel has two passes from the fourth unit on: the estimate is there.
        EXPECT_EQ(hasValue(r.estRelMSE), units >= 4) << "row " << i;
    }
    EXPECT_DOUBLE_EQ(log.records.back().spp, 8.0);
    EXPECT_DOUBLE_EQ(log.records.back().sppMin, 8.0);

    // The last row's true error is the final image's against the reference.
    std::string bytes;
    uint64_t spp = 0;
    bool final = false;
    ASSERT_TRUE(c_->result(job, false, v1::RESULT_FORMAT_EXR, &bytes, &spp, &final).ok());
    const fs::path exr = dir_ / "result.exr";
    std::ofstream(exr, std::ios::binary) << bytes;
    Image ref(kW, kH);
    for (float& v : ref.rgb) v = kRef;
    EXPECT_NEAR(log.records.back().relMSE, compareImages(readExr(exr.string()), ref).relmse, 1e-6);

    // An ended job's log is read back from its file, also after another restart.
    crashAndRestart();
    ASSERT_TRUE(c_->convergence(job, &pts).ok());
    EXPECT_EQ(pts.size(), 15u);
    EXPECT_EQ(fetchLog(job).records.size(), 15u);
}

TEST_F(FarmLog, ARetriedJobsLogStartsOverAndADeletedJobsGoes) {
    start();
    const std::string job = submitWithReference(4);
    std::string w = worker("w");
    completeUnits(w, 4);
    ASSERT_EQ(fetchLog(job).records.size(), 3u);
    v1::JobState st;
    ASSERT_TRUE(c_->cancel(job, &st).ok());
    v1::JobInfo j;
    ASSERT_TRUE(c_->retry(job, &j).ok());
    EXPECT_EQ(fetchLog(job).records.size(), 0u);
    completeUnits(w, 100);
    ASSERT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    ConvergenceLog log = fetchLog(job);
    ASSERT_EQ(log.records.size(), 7u);                 // 8 units, from the first pass complete on
    EXPECT_TRUE(hasValue(log.records.back().relMSE));  // the reference came back with it
    EXPECT_DOUBLE_EQ(log.records.back().cpuSeconds, 0.5 * 8);
    ASSERT_TRUE(c_->remove(job, &st).ok());
    EXPECT_FALSE(fs::exists(dir_ / "results" / (job + ".convergence.csv")));
}

TEST_F(FarmLog, AReferenceMustBeUploadedAndOfTheImagesSize) {
    start();
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
    s.set_width(kW);
    s.set_height(kH);
    s.set_spp(4);
    s.set_tile_size(32);
    Image small(8, 8);
    const std::string bytes = farm::encodeReference(small);
    *s.mutable_reference() = farm::toProto(digestOf(bytes));
    std::string id;
    EXPECT_EQ(c_->submit(s, &id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    c_->blobs().put(digestOf(bytes), bytes);
    grpc::Status st = c_->submit(s, &id);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("64x32"), std::string::npos) << st.error_message();
    // Bytes that are not a tile EXR at all.
    *s.mutable_reference() = farm::toProto(digestOf("not an exr"));
    c_->blobs().put(digestOf("not an exr"), "not an exr");
    EXPECT_EQ(c_->submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
