// Client requests with values no honest client sends: refused with INVALID_ARGUMENT naming
// the field, over raw gRPC.
#include <gtest/gtest.h>

#include "hostile_fixture.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

void expectInvalid(const grpc::Status& s, const std::string& field) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find(field), std::string::npos) << s.error_message();
}

}  // namespace

TEST_F(HostileTest, AGarbagePageTokenIsRefused) {
    start();
    submitOk(spec());
    for (const char* t : {"zzz", "12x", "-1", " 1", "99999999999999999999999"}) {
        v1::ListJobsRequest r;
        r.set_page_token(t);
        v1::ListJobsReply rep;
        auto c = ctx();
        expectInvalid(client_->ListJobs(c.get(), r, &rep), "page_token");
    }
    // The token of a page still works, and so does none.
    v1::ListJobsRequest r;
    r.set_page_size(1);
    v1::ListJobsReply rep;
    auto c = ctx();
    ASSERT_TRUE(client_->ListJobs(c.get(), r, &rep).ok());
    ASSERT_EQ(rep.jobs_size(), 1);
    EXPECT_TRUE(rep.next_page_token().empty());
    r.set_page_token("12345");  // the token of a page whose jobs have gone since
    c = ctx();
    ASSERT_TRUE(client_->ListJobs(c.get(), r, &rep).ok());
    EXPECT_EQ(rep.jobs_size(), 0);
}

TEST_F(HostileTest, AnUndefinedResultFormatIsRefused) {
    start();
    std::string id = submitOk(spec());
    v1::FetchResultRequest r;
    r.set_job_id(id);
    r.set_partial(true);
    r.set_format(static_cast<v1::ResultFormat>(9));
    auto c = ctx();
    auto reader = client_->FetchResult(c.get(), r);
    v1::FetchResultReply chunk;
    while (reader->Read(&chunk)) {
    }
    expectInvalid(reader->Finish(), "format");
}

TEST_F(HostileTest, AnUndefinedWorkerModeIsRefusedAndTheWorkerKeepsItsMode) {
    start();
    std::string w = registerWorker("w1");
    v1::SetWorkerModeRequest r;
    r.set_worker("w1");
    r.set_mode(static_cast<v1::WorkerMode>(7));
    v1::SetWorkerModeReply rep;
    auto c = ctx();
    expectInvalid(client_->SetWorkerMode(c.get(), r, &rep), "mode");
    // It still takes work.
    submitOk(spec());
    v1::LeaseWorkReply l;
    EXPECT_TRUE(lease(w, &l));
}

// The coordinator's own errors carry details, so that a client can tell its UNAVAILABLE (the
// state folder cannot be written) from gRPC's for a channel that failed.
TEST_F(HostileTest, TheCoordinatorsAnswersCarryDetails) {
    start();
    v1::GetJobRequest r;
    r.set_job_id("job-nope");
    v1::GetJobReply rep;
    auto c = ctx();
    grpc::Status s = client_->GetJob(c.get(), r, &rep);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_FALSE(s.error_details().empty());
    v1::DeleteJobRequest d;
    d.set_job_id("job-nope");
    v1::DeleteJobReply drep;
    c = ctx();
    s = client_->DeleteJob(c.get(), d, &drep);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_FALSE(s.error_details().empty());
    // A channel to nowhere fails without them.
    auto ch = grpc::CreateChannel("127.0.0.1:1", grpc::InsecureChannelCredentials());
    auto stub = v1::ClientService::NewStub(ch);
    c = ctx();
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    s = stub->GetJob(c.get(), r, &rep);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_TRUE(s.error_details().empty());
}
