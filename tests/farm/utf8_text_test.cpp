// Text from peers stays valid UTF-8 wherever the coordinator keeps it: cut on character
// boundaries, bad bytes replaced, and listings (gRPC and /api/) that never break on it, also
// after a restart.
#include <httplib.h>

#include <string>
#include <vector>

#include "hostile_fixture.h"
#include "http_server.h"
#include "tessera/farm/utf8.h"

namespace tessera::coord::testing {
namespace {

using farm::boundedText;
using farm::isValidUtf8;
using farm::toValidUtf8;
using farm::utf8Prefix;

TEST(Utf8, ValidatesAsRfc3629Says) {
    EXPECT_TRUE(isValidUtf8(""));
    EXPECT_TRUE(isValidUtf8("plain ascii"));
    EXPECT_TRUE(isValidUtf8("\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80"));  // é € 😀
    EXPECT_FALSE(isValidUtf8("\xC3"));                                   // cut
    EXPECT_FALSE(isValidUtf8("\x80"));                                   // lone continuation
    EXPECT_FALSE(isValidUtf8("\xC0\xAF"));                               // overlong '/'
    EXPECT_FALSE(isValidUtf8("\xE0\x80\xAF"));                           // overlong
    EXPECT_FALSE(isValidUtf8("\xED\xA0\x80"));                           // surrogate
    EXPECT_FALSE(isValidUtf8("\xF4\x90\x80\x80"));                       // above U+10FFFF
    EXPECT_FALSE(isValidUtf8("\xFF"));
}

TEST(Utf8, ReplacesBadBytesAndKeepsGoodOnes) {
    EXPECT_EQ(toValidUtf8("a\xFF"
                          "b"),
              "a\xEF\xBF\xBD"
              "b");
    EXPECT_EQ(toValidUtf8("\xC3\xA9"), "\xC3\xA9");
    EXPECT_EQ(toValidUtf8("x\xC3"), "x\xEF\xBF\xBD");
    EXPECT_TRUE(isValidUtf8(toValidUtf8("\xF0\x9F\x98")));
}

TEST(Utf8, CutsOnCharacterBoundaries) {
    const std::string s = std::string(2047, 'a') + "\xC3\xA9";  // 2,049 bytes
    EXPECT_EQ(utf8Prefix(s, 2048).size(), 2047u);
    EXPECT_EQ(utf8Prefix(s, 2049), s);
    const std::string cut = boundedText(s, 2048);
    EXPECT_TRUE(isValidUtf8(cut));
    EXPECT_LE(cut.size(), 2048u);
    EXPECT_EQ(cut.substr(cut.size() - 3), "\xE2\x80\xA6");
    EXPECT_EQ(boundedText("short", 2048), "short");
    // Every bound over a text of multi-byte characters gives valid text.
    const std::string euros = "\xE2\x82\xAC\xE2\x82\xAC\xE2\x82\xAC";
    for (size_t n = 0; n <= euros.size(); ++n) {
        EXPECT_TRUE(isValidUtf8(utf8Prefix(euros, n))) << n;
        EXPECT_TRUE(isValidUtf8(boundedText(euros, n))) << n;
        EXPECT_LE(boundedText(euros, n).size(), n);
    }
}

// A worker's failure message of 2,047 'a' and an 'é' (2,049 bytes) used to be cut inside
// the 'é': from then on no listing of the coordinator could be read or written.
TEST_F(HostileTest, AWorkersMessageCutMidCharacterBreaksNoListing) {
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w");
    const std::string msg = std::string(2047, 'a') + "\xC3\xA9";
    for (int i = 0; i < opts_.maxAttempts; ++i) {
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(failLease(w, l, msg).ok());
    }
    for (int round = 0; round < 2; ++round) {
        SCOPED_TRACE(round == 0 ? "before a restart" : "after a restart");
        v1::JobInfo j = job(id);
        EXPECT_EQ(j.state(), v1::JOB_STATE_FAILED);
        EXPECT_TRUE(isValidUtf8(j.error()));
        v1::ListJobsRequest lr;
        v1::ListJobsReply lrep;
        auto c = ctx();
        grpc::Status st = client_->ListJobs(c.get(), lr, &lrep);
        ASSERT_TRUE(st.ok()) << st.error_message();
        ASSERT_EQ(lrep.jobs_size(), 1);
        v1::ListUnitsRequest ur;
        ur.set_job_id(id);
        ur.set_failed_only(true);
        v1::ListUnitsReply urep;
        auto c2 = ctx();
        st = client_->ListUnits(c2.get(), ur, &urep);
        ASSERT_TRUE(st.ok()) << st.error_message();
        for (const auto& u : urep.units())
            for (const auto& f : u.failures()) EXPECT_TRUE(isValidUtf8(f.error()));
        auto http = startHttpServer(*coord_, "127.0.0.1:0", Authenticator::off(), ServerTls{});
        httplib::Client cli("127.0.0.1", http->port());
        for (const std::string& path : std::vector<std::string>{"/api/jobs", "/api/jobs/" + id,
                                                                "/api/jobs/" + id + "/units"}) {
            auto res = cli.Get(path);
            ASSERT_TRUE(res) << path;
            EXPECT_EQ(res->status, 200) << path << ": " << res->body.substr(0, 300);
        }
        http->stop();
        start();  // kill -9 and restart on the same state
    }
}

}  // namespace
}  // namespace tessera::coord::testing
