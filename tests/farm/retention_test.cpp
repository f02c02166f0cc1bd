// Retention of ended jobs (retention.h): which jobs a policy keeps, and a coordinator that
// forgets the others with their files and the blobs nobody references, keeps every queued,
// running and retained job whole, and applies the same policy to what it recovers.
#include "retention.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>

#include "coordinator_fixture.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::CoordinatorTest;
using namespace std::chrono_literals;

namespace {

namespace fs = std::filesystem;

std::set<std::string> idSet(std::vector<std::string> v) { return {v.begin(), v.end()}; }

TEST(Retention, ACountLimitKeepsTheJobsThatEndedLast) {
    std::vector<EndedJob> ended = {{"a", 100, 1}, {"b", 300, 2}, {"c", 200, 3}, {"d", 400, 4}};
    RetentionPolicy p{2, 0};
    EXPECT_EQ(idSet(beyondRetention(ended, p, 1000)), (std::set<std::string>{"a", "c"}));
    p.maxJobs = 4;
    EXPECT_TRUE(beyondRetention(ended, p, 1000).empty());
    // Equal end times: the later submission is the newer job.
    p.maxJobs = 1;
    EXPECT_EQ(idSet(beyondRetention({{"x", 5, 7}, {"y", 5, 8}}, p, 10)),
              (std::set<std::string>{"x"}));
}

TEST(Retention, AnAgeLimitRemovesWhatEndedLongerAgo) {
    std::vector<EndedJob> ended = {{"a", 100, 1}, {"b", 300, 2}, {"c", 950, 3}};
    RetentionPolicy p{0, 100};
    EXPECT_EQ(idSet(beyondRetention(ended, p, 1000)), (std::set<std::string>{"a", "b"}));
    // Both limits: a job goes when either says so.
    p.maxJobs = 1;
    p.maxSeconds = 800;
    EXPECT_EQ(idSet(beyondRetention(ended, p, 1000)), (std::set<std::string>{"a", "b"}));
    p = RetentionPolicy{0, 0, 0, 0};
    EXPECT_FALSE(p.limited());
    EXPECT_TRUE(beyondRetention(ended, p, 1e12).empty());
}

TEST(Retention, ResultFilesNameTheirJob) {
    EXPECT_EQ(jobOfResultFile("job-ab12-7.exr"), "job-ab12-7");
    EXPECT_EQ(jobOfResultFile("job-ab12-7.partial.exr"), "job-ab12-7");
    EXPECT_EQ(jobOfResultFile("job-ab12-7.convergence.csv.tmp"), "job-ab12-7");
    EXPECT_EQ(jobOfResultFile("noext"), "noext");
}

TEST(Retention, BlobHoldsRunOut) {
    BlobHolds h(60s);
    const auto t0 = BlobHolds::Clock::now();
    h.hold("aa", t0);
    EXPECT_TRUE(h.held("aa", t0 + 59s));
    EXPECT_FALSE(h.held("aa", t0 + 61s));
    EXPECT_FALSE(h.held("bb", t0));
    h.prune(t0 + 30s);
    EXPECT_EQ(h.size(), 1u);
    h.prune(t0 + 61s);
    EXPECT_EQ(h.size(), 0u);
    // A pin lasts until the last of its submissions unpins it, however long that takes.
    h.pin("cc");
    h.pin("cc");
    h.unpin("cc");
    EXPECT_TRUE(h.held("cc", t0 + 3600s));
    h.unpin("cc");
    EXPECT_FALSE(h.held("cc", t0));
    EXPECT_EQ(h.size(), 0u);
}

TEST(Retention, BlobsOfASpecAreItsSceneFilesAndReference) {
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->mutable_digest()->set_sha256("s");
    s.mutable_manifest()->add_files()->mutable_digest()->set_sha256("m");
    s.mutable_reference()->set_sha256("r");
    std::set<std::string> out;
    blobsOf(s, &out);
    EXPECT_EQ(out, (std::set<std::string>{"s", "m", "r"}));
}

// Jobs of one 32x32 tile and one pass, each with its own scene blob unless `scene` is given.
class RetentionTest : public CoordinatorTest {
protected:
    std::string submitOwn(const std::string& text, Digest* blob = nullptr) {
        const Digest d = digestOf(text);
        c_->blobs().put(d, text);
        if (blob) *blob = d;
        v1::JobSpec s;
        s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(d);
        s.set_width(32);
        s.set_height(32);
        s.set_spp(1);
        s.set_pass_spp(1);
        s.set_tile_size(32);
        std::string id;
        grpc::Status st = c_->submit(s, &id);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    }
    void renderAll(const std::string& w) {
        v1::LeaseWorkReply l;
        while (lease(w, &l)) complete(w, l, 1.0f);
    }
    bool known(const std::string& id) {
        v1::JobInfo j;
        grpc::Status st = c_->getJob(id, &j);
        EXPECT_TRUE(st.ok() || st.error_code() == grpc::StatusCode::NOT_FOUND);
        return st.ok();
    }
    grpc::StatusCode fetch(const std::string& id) {
        std::string bytes;
        uint64_t spp = 0;
        bool final = false;
        return c_->result(id, false, v1::RESULT_FORMAT_EXR, &bytes, &spp, &final).error_code();
    }
    bool blobOnDisk(const Digest& d) { return fs::exists(dir_ / "blobs" / d.sha256); }
};

TEST_F(RetentionTest, EndedJobsBeyondTheLimitGoWithTheirFilesAndUnusedBlobs) {
    retention_ = RetentionPolicy{2, 0};
    start(10s, /*sqlite=*/true);
    const std::string w = worker("w");
    Digest own0, shared;
    std::vector<std::string> ids;
    ids.push_back(submitOwn(kScene + "<!-- 0 -->", &own0));
    ids.push_back(submitOwn(kScene + "<!-- shared -->", &shared));
    renderAll(w);
    // Two ended jobs are within the limit (the coordinator also applies it every half second).
    const fs::path exr0 = dir_ / "results" / (ids[0] + ".exr");
    const fs::path log0 = dir_ / "results" / (ids[0] + ".convergence.csv");
    ASSERT_EQ(info(ids[0]).state(), v1::JOB_STATE_DONE);
    ASSERT_TRUE(fs::exists(exr0));
    ASSERT_TRUE(fs::exists(log0));
    ids.push_back(submitOwn(kScene + "<!-- shared -->"));  // still uses `shared`
    ids.push_back(submitOwn(kScene + "<!-- 3 -->"));
    renderAll(w);
    v1::JobState st;
    const std::string queued = submitOwn(kScene + "<!-- queued -->");
    ASSERT_EQ(info(ids[3]).state(), v1::JOB_STATE_DONE);

    c_->applyRetention();
    EXPECT_FALSE(known(ids[0]));
    EXPECT_FALSE(known(ids[1]));
    EXPECT_TRUE(known(ids[2]));
    EXPECT_TRUE(known(ids[3]));
    EXPECT_TRUE(known(queued));  // not ended: never counted, never removed
    EXPECT_EQ(fetch(ids[0]), grpc::StatusCode::NOT_FOUND);
    v1::JobInfo gone;
    EXPECT_NE(c_->getJob(ids[0], &gone).error_message().find("--retain-jobs"), std::string::npos);
    EXPECT_EQ(fetch(ids[3]), grpc::StatusCode::OK);
    EXPECT_FALSE(fs::exists(exr0));
    EXPECT_FALSE(fs::exists(log0));
    EXPECT_FALSE(fs::exists(dir_ / "results" / (ids[1] + ".png")));
    EXPECT_TRUE(fs::exists(dir_ / "results" / (ids[3] + ".exr")));
    EXPECT_FALSE(blobOnDisk(own0));
    EXPECT_TRUE(blobOnDisk(shared));  // job 2 still references it
    EXPECT_TRUE(blobOnDisk(scene_));  // no ended job named it: not a candidate
    EXPECT_EQ(c_->cancel(ids[0], &st).error_code(), grpc::StatusCode::NOT_FOUND);

    // A restart finds only what was kept, and the queued job runs to the end.
    c_.reset();
    start(10s, /*sqlite=*/true);
    EXPECT_FALSE(known(ids[0]));
    EXPECT_TRUE(known(ids[3]));
    EXPECT_EQ(info(queued).state(), v1::JOB_STATE_QUEUED);
    renderAll(worker("w2"));
    EXPECT_EQ(info(queued).state(), v1::JOB_STATE_DONE);
    c_->applyRetention();
    EXPECT_FALSE(known(ids[2]));
    EXPECT_TRUE(known(ids[3]));
    EXPECT_TRUE(known(queued));
    EXPECT_FALSE(blobOnDisk(shared));
}

TEST_F(RetentionTest, ARestartAppliesTheRetentionToWhatItRecovers) {
    retention_ = RetentionPolicy{0, 0, 0};  // no limit while the jobs run
    start(10s, /*sqlite=*/true);
    const std::string w = worker("w");
    std::vector<std::string> ids;
    for (int i = 0; i < 3; ++i) ids.push_back(submitOwn(fmt::format("{}<!-- {} -->", kScene, i)));
    renderAll(w);
    const std::string running = submitOwn(kScene + "<!-- running -->");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));  // leased, never completed: resumed after the restart
    c_->applyRetention();
    for (const auto& id : ids) EXPECT_TRUE(known(id));
    // What a crash between a removal and its files leaves, and an upload never submitted.
    { std::ofstream(dir_ / "results" / "job-gone-9.exr") << "x"; }
    fs::create_directories(dir_ / "jobs" / "job-gone-9");
    const Digest orphan = digestOf("<scene/><!-- never submitted -->");
    c_->blobs().put(orphan, "<scene/><!-- never submitted -->");
    c_.reset();

    retention_ = RetentionPolicy{1, 0};
    start(10s, /*sqlite=*/true);
    EXPECT_FALSE(known(ids[0]));
    EXPECT_FALSE(known(ids[1]));
    EXPECT_TRUE(known(ids[2]));
    EXPECT_FALSE(fs::exists(dir_ / "results" / (ids[0] + ".exr")));
    EXPECT_TRUE(fs::exists(dir_ / "results" / (ids[2] + ".exr")));
    EXPECT_FALSE(fs::exists(dir_ / "results" / "job-gone-9.exr"));
    EXPECT_FALSE(fs::exists(dir_ / "jobs" / "job-gone-9"));
    EXPECT_FALSE(fs::exists(dir_ / "blobs" / orphan.sha256));
    // The running job lost nothing: it resumes and finishes.
    EXPECT_TRUE(fs::exists(dir_ / "jobs" / running));
    renderAll(worker("w2"));
    EXPECT_EQ(info(running).state(), v1::JOB_STATE_DONE);
    c_->applyRetention();
    EXPECT_FALSE(known(ids[2]));
    EXPECT_TRUE(known(running));
}

TEST_F(RetentionTest, AnAgeLimitRemovesJobsOnceTheyAreOldEnough) {
    retention_ = RetentionPolicy{0, 3600};
    start(10s, /*sqlite=*/true);
    const std::string id = submitOwn(kScene + "<!-- aged -->");
    renderAll(worker("w"));
    c_->applyRetention();
    EXPECT_TRUE(known(id));  // ended just now
    c_.reset();
    retention_ = RetentionPolicy{0, 1e-9};
    start(10s, /*sqlite=*/true);
    EXPECT_FALSE(known(id));
}

TEST_F(RetentionTest, AHeldBlobOutlivesItsLastJob) {
    retention_ = RetentionPolicy{1, 0};
    start(10s, /*sqlite=*/true);
    const std::string w = worker("w");
    Digest d;
    const std::string first = submitOwn(kScene + "<!-- reused -->", &d);
    renderAll(w);
    // A client asks whether the blob is here (it is), then submits a job that uses it; the
    // first job falls out of retention in between.
    c_->holdBlob(d);
    submitOwn(kScene + "<!-- other -->");
    renderAll(w);
    c_->applyRetention();
    EXPECT_FALSE(known(first));
    EXPECT_TRUE(blobOnDisk(d));
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(d);
    s.set_width(32);
    s.set_height(32);
    s.set_spp(1);
    s.set_tile_size(32);
    std::string id;
    EXPECT_TRUE(c_->submit(s, &id).ok());
}

}  // namespace
