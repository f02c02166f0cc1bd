// Pausing, resuming and extending jobs, over raw gRPC: a paused job leases nothing while the
// units it had out are merged, it stays paused across a kill -9 and is never failed for want
// of a worker; an extended job (running, paused or done, also after a restart) ends with the
// image of a job submitted with its new spp from the start.
#include <gtest/gtest.h>

#include <cmath>

#include "auth.h"
#include "hostile_fixture.h"
#include "tessera/image.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

// A sample's value: depends on its index, so that a sample range merged twice, or missed,
// moves the pixel.
double sampleValue(uint64_t s, int x, int y, int c) {
    return 0.25 + 0.01 * double(s % 17) + 0.003 * double(s) + 0.05 * ((x + y) % 3) + 0.1 * c;
}

}  // namespace

class PauseExtend : public HostileTest {
protected:
    // What an honest worker returns for the unit: every sample of its range, weight 1.
    static WeightedTile rangedTile(const v1::WorkUnit& u) {
        WeightedTile t;
        t.allocate(farm::fromProto(u.tile()), 1, u.width(), u.height());
        t.sampleBegin = u.sample_begin();
        t.sampleEnd = u.sample_end();
        for (int y = t.tile.y0; y < t.tile.y1; ++y)
            for (int x = t.tile.x0; x < t.tile.x1; ++x) {
                const size_t i = t.index(x, y);
                for (int c = 0; c < 3; ++c) {
                    double sum = 0;
                    for (uint64_t s = u.sample_begin(); s < u.sample_end(); ++s)
                        sum += sampleValue(s, x, y, c);
                    t.rgbw[i * 4 + c] = float(sum);
                }
                t.rgbw[i * 4 + 3] = float(u.sample_end() - u.sample_begin());
                t.count[i] = uint32_t(u.sample_end() - u.sample_begin());
            }
        return t;
    }
    void renderRanged(const std::string& w) {
        v1::LeaseWorkReply l;
        while (lease(w, &l)) ASSERT_TRUE(complete(w, l, rangedTile(l.unit())).merged());
    }
    v1::JobSpec specOf(uint64_t spp, uint64_t passSpp) const {
        v1::JobSpec s = spec(spp);
        s.set_pass_spp(passSpp);
        s.set_seed(7);
        return s;
    }
    grpc::Status pause(const std::string& id, v1::JobInfo* out = nullptr) {
        v1::PauseJobRequest r;
        r.set_job_id(id);
        v1::PauseJobReply rep;
        auto c = ctx();
        grpc::Status st = client_->PauseJob(c.get(), r, &rep);
        if (out) *out = rep.job();
        return st;
    }
    grpc::Status resume(const std::string& id) {
        v1::ResumeJobRequest r;
        r.set_job_id(id);
        v1::ResumeJobReply rep;
        auto c = ctx();
        return client_->ResumeJob(c.get(), r, &rep);
    }
    grpc::Status extend(const std::string& id, uint64_t spp, double target = 0,
                        v1::JobInfo* out = nullptr) {
        v1::ExtendJobRequest r;
        r.set_job_id(id);
        r.set_spp(spp);
        r.set_target_error(target);
        v1::ExtendJobReply rep;
        auto c = ctx();
        grpc::Status st = client_->ExtendJob(c.get(), r, &rep);
        if (out) *out = rep.job();
        return st;
    }
    Image result(const std::string& id) {
        return readExr((dir_ / "results" / (id + ".exr")).string());
    }
    // The image equals the mean of every sample in [0, spp) (float sums apart).
    static void expectSamples(const Image& img, uint64_t spp) {
        ASSERT_EQ(img.width, 64);
        double worst = 0;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x)
                for (int c = 0; c < 3; ++c) {
                    double sum = 0;
                    for (uint64_t s = 0; s < spp; ++s) sum += sampleValue(s, x, y, c);
                    worst = std::max(worst, std::abs(img.at(x, y)[c] - sum / double(spp)));
                }
        EXPECT_LT(worst, 1e-5) << "the image is not the mean of samples [0, " << spp << ")";
    }
    static void expectSameImage(const Image& a, const Image& b) {
        ASSERT_EQ(a.width, b.width);
        ASSERT_EQ(a.height, b.height);
        double worst = 0;
        for (int y = 0; y < a.height; ++y)
            for (int x = 0; x < a.width; ++x)
                for (int c = 0; c < 3; ++c)
                    worst = std::max(worst, double(std::abs(a.at(x, y)[c] - b.at(x, y)[c])));
        EXPECT_LT(worst, 1e-5);
    }
};

TEST_F(PauseExtend, APausedJobLeasesNothingAndMergesWhatWasOut) {
    start();
    const std::string id = submitOk(specOf(4, 1));
    const std::string w = registerWorker("w1");
    v1::LeaseWorkReply out;
    ASSERT_TRUE(lease(w, &out));
    v1::JobInfo info;
    ASSERT_TRUE(pause(id, &info).ok());
    EXPECT_EQ(info.state(), v1::JOB_STATE_PAUSED);
    EXPECT_EQ(farm::stateName(info.state()), "paused");
    v1::LeaseWorkReply none;
    EXPECT_FALSE(lease(w, &none));
    EXPECT_TRUE(complete(w, out, rangedTile(out.unit())).merged());
    EXPECT_EQ(job(id).units_done(), 1u);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_PAUSED);
    EXPECT_TRUE(pause(id).ok());  // again: as it is
    ASSERT_TRUE(resume(id).ok());
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_RUNNING);
    renderRanged(w);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    expectSamples(result(id), 4);
    EXPECT_EQ(pause(id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_EQ(resume(id).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(PauseExtend, AQueuedJobPausedGoesBackToTheQueue) {
    start();
    const std::string id = submitOk(specOf(4, 1));
    ASSERT_TRUE(pause(id).ok());
    ASSERT_TRUE(resume(id).ok());
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_QUEUED);
}

TEST_F(PauseExtend, PausedSurvivesAKillAndResumesWhereItWas) {
    start();
    const std::string id = submitOk(specOf(4, 1));
    const std::string w = registerWorker("w1");
    for (int i = 0; i < 3; ++i) {
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, rangedTile(l.unit())).merged());
    }
    ASSERT_TRUE(pause(id).ok());
    stop();
    start();
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_PAUSED);
    EXPECT_EQ(job(id).units_done(), 3u);
    const std::string w2 = registerWorker("w2");
    v1::LeaseWorkReply none;
    EXPECT_FALSE(lease(w2, &none));
    ASSERT_TRUE(resume(id).ok());
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_RUNNING);
    renderRanged(w2);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    expectSamples(result(id), 4);
}

TEST_F(PauseExtend, APausedJobIsNotFailedForWantOfAWorker) {
    opts_.blocklistAfter = 1;
    start();
    const std::string id = submitOk(specOf(4, 1));
    const std::string bad = registerWorker("bad"), good = registerWorker("good");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(bad, &l));
    v1::CompleteWorkRequest f;
    f.set_worker_id(bad);
    f.set_lease_id(l.lease_id());
    f.set_error("out of memory");
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(f, &rep).ok());
    ASSERT_TRUE(pause(id).ok());
    // The only worker it may take leaves: a paused job waits, it takes nothing anyway.
    {
        v1::DeregisterWorkerRequest d;
        d.set_worker_id(good);
        v1::DeregisterWorkerReply dr;
        auto c = ctx();
        ASSERT_TRUE(worker_->DeregisterWorker(c.get(), d, &dr).ok());
    }
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_PAUSED);
    // Resumed, it is failed as any job no online worker may take.
    ASSERT_TRUE(resume(id).ok());
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_FAILED);
}

TEST_F(PauseExtend, ADoneJobExtendedEqualsOneSubmittedWithItsSpp) {
    start();
    // Passes [0,3), [3,4) then [4,7), [7,10); from scratch [0,3), [3,6), [6,9), [9,10):
    // other cuts of the same samples.
    const std::string a = submitOk(specOf(4, 3));
    const std::string w = registerWorker("w1");
    renderRanged(w);
    ASSERT_EQ(job(a).state(), v1::JOB_STATE_DONE);
    expectSamples(result(a), 4);
    v1::JobInfo info;
    ASSERT_TRUE(extend(a, 10, 0, &info).ok());
    EXPECT_EQ(info.state(), v1::JOB_STATE_QUEUED);
    EXPECT_EQ(info.spp(), 10u);
    EXPECT_EQ(info.passes(), 4u);
    EXPECT_EQ(info.units_done(), 4u);  // its 2 passes of 2 tiles, not rendered again
    renderRanged(w);
    ASSERT_EQ(job(a).state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(job(a).units_done(), 8u);
    const std::string b = submitOk(specOf(10, 3));
    renderRanged(w);
    ASSERT_EQ(job(b).state(), v1::JOB_STATE_DONE);
    expectSamples(result(a), 10);
    expectSameImage(result(a), result(b));
}

TEST_F(PauseExtend, ADoneJobIsExtendedAfterAKill) {
    start();
    const std::string a = submitOk(specOf(4, 0));  // passes sized by the coordinator
    const std::string w = registerWorker("w1");
    renderRanged(w);
    ASSERT_EQ(job(a).state(), v1::JOB_STATE_DONE);
    stop();
    start();
    ASSERT_TRUE(extend(a, 9).ok());
    // Half of it, then a kill: the rest is rendered after the restart, nothing twice.
    const std::string w2 = registerWorker("w2");
    for (int i = 0; i < 4; ++i) {
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w2, &l));
        ASSERT_TRUE(complete(w2, l, rangedTile(l.unit())).merged());
    }
    stop();
    start();
    EXPECT_EQ(job(a).spp(), 9u);
    const std::string w3 = registerWorker("w3");
    renderRanged(w3);
    ASSERT_EQ(job(a).state(), v1::JOB_STATE_DONE);
    expectSamples(result(a), 9);
}

TEST_F(PauseExtend, ARunningOrPausedJobExtendedKeepsItsPasses) {
    start();
    const std::string a = submitOk(specOf(5, 2));  // [0,2) [2,4) [4,5)
    const std::string w = registerWorker("w1");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(complete(w, l, rangedTile(l.unit())).merged());
    ASSERT_TRUE(pause(a).ok());
    v1::JobInfo info;
    ASSERT_TRUE(extend(a, 8, 0, &info).ok());  // then [5,7) [7,8)
    EXPECT_EQ(info.state(), v1::JOB_STATE_PAUSED);
    EXPECT_EQ(info.passes(), 5u);
    v1::LeaseWorkReply none;
    EXPECT_FALSE(lease(w, &none));
    stop();
    start();
    EXPECT_EQ(job(a).spp(), 8u);
    EXPECT_EQ(job(a).passes(), 5u);
    ASSERT_TRUE(resume(a).ok());
    const std::string w2 = registerWorker("w2");
    renderRanged(w2);
    ASSERT_EQ(job(a).state(), v1::JOB_STATE_DONE);
    expectSamples(result(a), 8);
}

TEST_F(PauseExtend, ExtendRefusesWhatItCannotDo) {
    start();
    const std::string a = submitOk(specOf(4, 1));
    EXPECT_EQ(extend(a, 3).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(extend(a, 0, 0.01).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(extend(a, 0).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    v1::CancelJobRequest r;
    r.set_job_id(a);
    v1::CancelJobReply rep;
    auto c = ctx();
    ASSERT_TRUE(client_->CancelJob(c.get(), r, &rep).ok());
    grpc::Status st = extend(a, 8);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(st.error_message().find("retry"), std::string::npos) << st.error_message();
    EXPECT_EQ(extend("job-none-1", 8).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(PauseExtend, ATargetErrorJobTakesALowerTarget) {
    start();
    v1::JobSpec s = specOf(16, 1);
    s.set_target_error(0.5);
    const std::string a = submitOk(s);
    v1::JobInfo info;
    EXPECT_EQ(extend(a, 0, 0.9).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    ASSERT_TRUE(extend(a, 32, 0.01, &info).ok());
    EXPECT_DOUBLE_EQ(info.target_error(), 0.01);
    EXPECT_EQ(info.spp(), 32u);
    stop();
    start();
    EXPECT_DOUBLE_EQ(job(a).target_error(), 0.01);
    EXPECT_EQ(job(a).spp(), 32u);
}

class PauseOwner : public PauseExtend {
protected:
    void TearDown() override {
        PauseExtend::TearDown();
        auth_.reset();
    }
    std::unique_ptr<Authenticator> auth_;
};

TEST_F(PauseOwner, OnlyItsOwnerOrAnAdminPausesAJob) {
    const std::string alice = "alice-token-0123456789abcdef", bob = "bob-token-0123456789abcdef",
                      admin = "admin-token-0123456789abcdef";
    auth_ = std::make_unique<Authenticator>(std::vector<std::string>{alice, bob},
                                            std::vector<std::string>{},
                                            std::vector<std::string>{admin});
    coord_ = std::make_unique<Coordinator>(opts_,
                                           std::make_unique<SqliteStateStore>(dir_ / "tessera.db"));
    server_ = startServer(*coord_, "127.0.0.1:0", *auth_);
    auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port),
                                  grpc::InsecureChannelCredentials());
    client_ = v1::ClientService::NewStub(ch);
    auto as = [](const std::string& token) {
        auto c = ctx();
        c->AddMetadata("authorization", "Bearer " + token);
        return c;
    };
    v1::SubmitJobRequest sr;
    *sr.mutable_spec() = spec();
    sr.mutable_spec()->mutable_manifest()->mutable_scene()->set_path("scene.xml");
    v1::SubmitJobReply srep;
    const std::string scene = sceneWith(1);
    {
        v1::UploadBlobsReply rep;
        auto c = as(alice);
        auto w = client_->UploadBlobs(c.get(), &rep);
        v1::UploadBlobsRequest m;
        *m.mutable_digest() = farm::toProto(digestOf(scene));
        m.set_data(scene);
        w->Write(m);
        w->WritesDone();
        ASSERT_TRUE(w->Finish().ok());
    }
    *sr.mutable_spec()->mutable_manifest()->mutable_scene()->mutable_digest() =
        farm::toProto(digestOf(scene));
    {
        auto c = as(alice);
        ASSERT_TRUE(client_->SubmitJob(c.get(), sr, &srep).ok());
    }
    auto call = [&](const std::string& token, bool pauseIt) {
        auto c = as(token);
        if (pauseIt) {
            v1::PauseJobRequest r;
            r.set_job_id(srep.job_id());
            v1::PauseJobReply rep;
            return client_->PauseJob(c.get(), r, &rep);
        }
        v1::ExtendJobRequest r;
        r.set_job_id(srep.job_id());
        r.set_spp(8);
        v1::ExtendJobReply rep;
        return client_->ExtendJob(c.get(), r, &rep);
    };
    EXPECT_EQ(call(bob, true).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(call(bob, false).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_TRUE(call(alice, true).ok());
    EXPECT_TRUE(call(admin, false).ok());
}
