// Ended jobs count against a byte limit (--max-ended-bytes): what they keep (records, specs,
// results) cannot grow without bound however many a client submits and cancels. Over raw
// gRPC, as a client cycling large submissions would.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "hostile_fixture.h"
#include "retention.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

grpc::StatusCode getJob(v1::ClientService::Stub& client, const std::string& id,
                        std::string* message = nullptr) {
    v1::GetJobRequest r;
    r.set_job_id(id);
    v1::GetJobReply rep;
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    grpc::Status st = client.GetJob(&c, r, &rep);
    if (message) *message = st.error_message();
    return st.error_code();
}

}  // namespace

TEST_F(HostileTest, EndedJobsBeyondTheByteLimitAreRetired) {
    // Out of the way: only the byte limit retires here.
    opts_.retention.maxJobs = 0;
    opts_.retention.maxSeconds = 0;
    start();
    // A large but legitimate spec: the same mesh under 2,500 names (about 250 KB).
    const Digest mesh = upload("v 0 0 0\n");
    v1::JobSpec big = spec();
    for (int i = 0; i < 2500; ++i) {
        v1::SceneFile* f = big.mutable_manifest()->add_files();
        f->set_path(fmt::format("meshes/a-rather-long-folder-name/mesh-number-{:05}.obj", i));
        *f->mutable_digest() = farm::toProto(mesh);
    }
    const uint64_t specBytes = big.ByteSizeLong();
    ASSERT_GT(specBytes, 200000u);
    // Three such ended jobs fit, four do not.
    stop();
    opts_.retention.maxBytes = specBytes * 7 / 2;
    start();
    upload("v 0 0 0\n");  // a restart may have collected it: no job named it
    std::vector<std::string> ids;
    for (int i = 0; i < 8; ++i) {
        ids.push_back(submitOk(big));
        v1::CancelJobRequest r;
        r.set_job_id(ids.back());
        v1::CancelJobReply rep;
        auto c = ctx();
        ASSERT_TRUE(client_->CancelJob(c.get(), r, &rep).ok());
    }
    coord_->applyRetention();
    for (size_t i = 0; i < ids.size(); ++i) {
        std::string msg;
        const grpc::StatusCode code = getJob(*client_, ids[i], &msg);
        if (i + 3 < ids.size()) {
            EXPECT_EQ(code, grpc::StatusCode::NOT_FOUND) << "job " << i << " is still kept";
            EXPECT_NE(msg.find("--max-ended-bytes"), std::string::npos) << msg;
        } else {
            EXPECT_EQ(code, grpc::StatusCode::OK) << "job " << i << ": " << msg;
        }
    }
    // A queued or running job never counts, and the latest ended job stays whatever its size.
    const std::string queued = submitOk(big);
    stop();
    opts_.retention.maxBytes = 1;
    start();
    coord_->applyRetention();
    EXPECT_EQ(getJob(*client_, queued), grpc::StatusCode::OK);
    EXPECT_EQ(getJob(*client_, ids[7]), grpc::StatusCode::OK);
    EXPECT_EQ(getJob(*client_, ids[6]), grpc::StatusCode::NOT_FOUND);
}

// The byte limit's arithmetic: the latest ended jobs whose bytes fit are kept.
TEST(EndedBytes, TheLatestJobsThatFitAreKept) {
    RetentionPolicy p;
    p.maxJobs = 0;
    p.maxSeconds = 0;
    p.maxBytes = 100;
    std::vector<EndedJob> ended = {
        {"a", 1, 1, 40}, {"b", 2, 2, 40}, {"c", 3, 3, 40}, {"d", 4, 4, 10}};
    EXPECT_FALSE(withinRetention(ended, p));
    std::vector<std::string> out = beyondRetention(ended, p, 10);
    std::sort(out.begin(), out.end());
    // d and c fit (50), b makes 90, a makes 130.
    EXPECT_EQ(out, (std::vector<std::string>{"a"}));
    p.maxBytes = 5;  // the latest is kept even so
    out = beyondRetention(ended, p, 10);
    std::sort(out.begin(), out.end());
    EXPECT_EQ(out, (std::vector<std::string>{"a", "b", "c"}));
    p.maxBytes = 0;
    EXPECT_TRUE(withinRetention(ended, p));
    EXPECT_TRUE(beyondRetention(ended, p, 10).empty());
}

// Measured once its files are written, again when it ended anew, forgotten once gone.
TEST(EndedBytes, AJobIsMeasuredOnceItSettled) {
    EndedJobBytes cache;
    int calls = 0;
    auto measure = [&] { return uint64_t(++calls * 100); };
    EXPECT_EQ(cache.of("j", 1.0, false, measure), 100u);  // a partial image is being written
    EXPECT_EQ(cache.of("j", 1.0, true, measure), 200u);
    EXPECT_EQ(cache.of("j", 1.0, true, measure), 200u);
    EXPECT_EQ(cache.of("j", 2.0, true, measure), 300u);  // retried, ended again
    cache.prune();
    cache.prune();  // not asked for in between: gone
    EXPECT_EQ(cache.of("j", 2.0, true, measure), 400u);
    EXPECT_EQ(calls, 4);
}
