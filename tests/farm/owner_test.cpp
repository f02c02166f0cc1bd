// Jobs belong to the client token that submitted them: another client may read them but
// change them only with an admin token. Over raw gRPC and HTTP with tokens.
#include <gtest/gtest.h>
#include <httplib.h>

#include <nlohmann/json.hpp>

#include "auth.h"
#include "hostile_fixture.h"
#include "http_server.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;
using json = nlohmann::json;

namespace {

const std::string kAlice = "alice-token-0123456789abcdef";
const std::string kBob = "bob-token-0123456789abcdef";
const std::string kAdmin = "admin-token-0123456789abcdef";
const std::string kWorkerToken = "worker-token-0123456789abcdef";

}  // namespace

class OwnerTest : public HostileTest {
protected:
    void startWithTokens() {
        stop();
        auth_ = std::make_unique<Authenticator>(std::vector<std::string>{kAlice, kBob},
                                                std::vector<std::string>{kWorkerToken},
                                                std::vector<std::string>{kAdmin});
        coord_ = std::make_unique<Coordinator>(
            opts_, std::make_unique<SqliteStateStore>(dir_ / "tessera.db"));
        server_ = startServer(*coord_, "127.0.0.1:0", *auth_);
        auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port),
                                      grpc::InsecureChannelCredentials());
        client_ = v1::ClientService::NewStub(ch);
        worker_ = v1::WorkerService::NewStub(ch);
        const std::string scene = "<scene/>";
        scene_ = digestOf(scene);
        v1::UploadBlobsReply rep;
        auto c = as(kAlice);
        auto w = client_->UploadBlobs(c.get(), &rep);
        v1::UploadBlobsRequest m;
        *m.mutable_digest() = farm::toProto(scene_);
        m.set_data(scene);
        w->Write(m);
        w->WritesDone();
        ASSERT_TRUE(w->Finish().ok());
    }
    void TearDown() override {
        if (http_) http_->stop();
        http_.reset();
        HostileTest::TearDown();
    }
    static std::unique_ptr<grpc::ClientContext> as(const std::string& token) {
        auto c = ctx();
        c->AddMetadata("authorization", "Bearer " + token);
        return c;
    }
    std::string submitAs(const std::string& token) {
        v1::SubmitJobRequest r;
        *r.mutable_spec() = spec();
        v1::SubmitJobReply rep;
        auto c = as(token);
        grpc::Status s = client_->SubmitJob(c.get(), r, &rep);
        EXPECT_TRUE(s.ok()) << s.error_message();
        return rep.job_id();
    }
    v1::JobInfo jobAs(const std::string& token, const std::string& id) {
        v1::GetJobRequest r;
        r.set_job_id(id);
        v1::GetJobReply rep;
        auto c = as(token);
        EXPECT_TRUE(client_->GetJob(c.get(), r, &rep).ok());
        return rep.job();
    }
    grpc::Status cancelAs(const std::string& token, const std::string& id) {
        v1::CancelJobRequest r;
        r.set_job_id(id);
        v1::CancelJobReply rep;
        auto c = as(token);
        return client_->CancelJob(c.get(), r, &rep);
    }
    grpc::Status priorityAs(const std::string& token, const std::string& id, int p) {
        v1::SetJobPriorityRequest r;
        r.set_job_id(id);
        r.set_priority(p);
        v1::SetJobPriorityReply rep;
        auto c = as(token);
        grpc::Status s = client_->SetJobPriority(c.get(), r, &rep);
        if (s.ok()) {
            EXPECT_FALSE(rep.job().owner().empty());
        }
        return s;
    }
    grpc::Status retryAs(const std::string& token, const std::string& id) {
        v1::RetryJobRequest r;
        r.set_job_id(id);
        v1::RetryJobReply rep;
        auto c = as(token);
        return client_->RetryJob(c.get(), r, &rep);
    }
    grpc::Status deleteAs(const std::string& token, const std::string& id) {
        v1::DeleteJobRequest r;
        r.set_job_id(id);
        v1::DeleteJobReply rep;
        auto c = as(token);
        return client_->DeleteJob(c.get(), r, &rep);
    }
    grpc::Status clearBlocklistAs(const std::string& token, const std::string& job) {
        v1::ClearBlocklistRequest r;
        r.set_worker("w1");
        r.set_job_id(job);
        v1::ClearBlocklistReply rep;
        auto c = as(token);
        return client_->ClearBlocklist(c.get(), r, &rep);
    }

    std::unique_ptr<Authenticator> auth_;
    std::unique_ptr<HttpServer> http_;
};

namespace {

void expectRefused(const grpc::Status& s, const std::string& owner) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
    EXPECT_NE(s.error_message().find(owner), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find("admin token"), std::string::npos) << s.error_message();
}

}  // namespace

TEST_F(OwnerTest, OnlyTheOwnerOrAnAdminChangesAJob) {
    startWithTokens();
    const std::string id = submitAs(kAlice);
    const std::string owner = jobAs(kBob, id).owner();
    EXPECT_EQ(owner.rfind("token-", 0), 0u) << owner;
    EXPECT_EQ(jobAs(kAlice, id).owner(), owner);

    // Bob reads it, in the listing too, but changes nothing.
    v1::ListJobsReply list;
    auto c = as(kBob);
    ASSERT_TRUE(client_->ListJobs(c.get(), v1::ListJobsRequest(), &list).ok());
    ASSERT_EQ(list.jobs_size(), 1);
    EXPECT_EQ(list.jobs(0).owner(), owner);
    expectRefused(cancelAs(kBob, id), owner);
    expectRefused(priorityAs(kBob, id, 5), owner);
    expectRefused(deleteAs(kBob, id), owner);
    expectRefused(clearBlocklistAs(kBob, id), owner);
    EXPECT_EQ(jobAs(kAlice, id).state(), v1::JOB_STATE_QUEUED);

    // Alice changes her own; the admin changes anyone's.
    EXPECT_TRUE(priorityAs(kAlice, id, 3).ok());
    EXPECT_TRUE(priorityAs(kAdmin, id, 4).ok());
    EXPECT_EQ(jobAs(kBob, id).priority(), 4);
    EXPECT_TRUE(cancelAs(kAlice, id).ok());
    expectRefused(retryAs(kBob, id), owner);
    EXPECT_TRUE(retryAs(kAdmin, id).ok());
    EXPECT_TRUE(cancelAs(kAdmin, id).ok());
    expectRefused(deleteAs(kBob, id), owner);
    EXPECT_TRUE(deleteAs(kAdmin, id).ok());

    // Bob's own job is his, and an unknown job is still "not found".
    const std::string bobs = submitAs(kBob);
    EXPECT_NE(jobAs(kBob, bobs).owner(), owner);
    EXPECT_TRUE(cancelAs(kBob, bobs).ok());
    EXPECT_EQ(cancelAs(kBob, "job-nope").error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(OwnerTest, AnAdminTokenIsNoWorkerToken) {
    startWithTokens();
    v1::RegisterWorkerRequest r;
    r.set_name("w");
    v1::RegisterWorkerReply rep;
    auto c = as(kAdmin);
    EXPECT_EQ(worker_->RegisterWorker(c.get(), r, &rep).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(OwnerTest, TheDashboardShowsOwnersAndKeepsToThem) {
    startWithTokens();
    const std::string id = submitAs(kAlice);
    const std::string owner = jobAs(kAlice, id).owner();
    http_ = startHttpServer(*coord_, "127.0.0.1:0", *auth_, ServerTls{});
    httplib::Client cli("127.0.0.1", http_->port());
    auto bearer = [](const std::string& t) {
        return httplib::Headers{{"Authorization", "Bearer " + t}};
    };
    auto r = cli.Get("/api/jobs", bearer(kBob));
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(json::parse(r->body)["jobs"][0]["owner"], owner);
    for (const char* op : {"/cancel", "/retry", "/delete"}) {
        r = cli.Post("/api/jobs/" + id + op, bearer(kBob), "{}", "application/json");
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 403) << op << ": " << r->body;
        EXPECT_NE(r->body.find(owner), std::string::npos) << r->body;
    }
    r = cli.Post("/api/jobs/" + id + "/priority", bearer(kBob), R"({"priority": 2})",
                 "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403) << r->body;
    r = cli.Post("/api/jobs/" + id + "/priority", bearer(kAdmin), R"({"priority": 2})",
                 "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << r->body;
    r = cli.Post("/api/jobs/" + id + "/cancel", bearer(kAlice), "{}", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << r->body;
}

// Without tokens (loopback) everyone is "local" and owns every job.
TEST_F(HostileTest, WithoutTokensEveryJobIsLocal) {
    start();
    const std::string id = submitOk(spec());
    EXPECT_EQ(job(id).owner(), "local");
    v1::CancelJobRequest r;
    r.set_job_id(id);
    v1::CancelJobReply rep;
    auto c = ctx();
    EXPECT_TRUE(client_->CancelJob(c.get(), r, &rep).ok());
}
