// Bearer tokens per role and the loopback rule, without a network.
#include "auth.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tessera/error.h"

using namespace tessera;
using coord::Authenticator;
using coord::Role;

namespace {
const std::string kClient = "client-token-0123456789abcdef";
const std::string kWorker = "worker-token-0123456789abcdef";
}  // namespace

TEST(Auth, OffAcceptsEverything) {
    const Authenticator& a = Authenticator::off();
    EXPECT_FALSE(a.enabled());
    EXPECT_TRUE(a.check(Role::Client, "").ok());
    EXPECT_TRUE(a.check(Role::Worker, "Bearer nonsense").ok());
}

TEST(Auth, EachRoleNeedsItsOwnToken) {
    Authenticator a({kClient}, {kWorker});
    EXPECT_TRUE(a.check(Role::Client, "Bearer " + kClient).ok());
    EXPECT_TRUE(a.check(Role::Worker, "Bearer " + kWorker).ok());
    auto s = a.check(Role::Client, "Bearer " + kWorker);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_NE(s.error_message().find("worker token cannot make client calls"), std::string::npos);
    s = a.check(Role::Worker, "Bearer " + kClient);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(a.check(Role::Client, "").error_code(), grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(a.check(Role::Client, kClient).error_code(), grpc::StatusCode::UNAUTHENTICATED)
        << "the scheme is required";
    EXPECT_EQ(a.check(Role::Client, "Bearer " + kClient + "x").error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(a.check(Role::Client, "Bearer " + kClient.substr(1)).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
}

TEST(Auth, SeveralTokensForRotation) {
    Authenticator a({kClient, kClient + "-next"}, {kWorker});
    EXPECT_TRUE(a.check(Role::Client, "Bearer " + kClient).ok());
    EXPECT_TRUE(a.check(Role::Client, "Bearer " + kClient + "-next").ok());
}

TEST(Auth, ARoleWithoutTokensIsClosedOnceAuthIsOn) {
    Authenticator a({}, {kWorker});
    EXPECT_TRUE(a.enabled());
    EXPECT_EQ(a.check(Role::Client, "Bearer " + kClient).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_TRUE(a.check(Role::Worker, "Bearer " + kWorker).ok());
}

TEST(Auth, TokenFilesSkipCommentsAndRejectWeakTokensWithTheLine) {
    {
        std::ofstream("tokens.txt") << "# rotated 2026-12\n\n"
                                    << kClient << "\n  " << kWorker << "  \n";
    }
    auto t = coord::readTokens("tokens.txt");
    ASSERT_EQ(t.size(), 2u);
    EXPECT_EQ(t[0], kClient);
    EXPECT_EQ(t[1], kWorker);
    { std::ofstream("weak.txt") << kClient << "\nshort\n"; }
    try {
        coord::readTokens("weak.txt");
        FAIL() << "a 5-character token was accepted";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("weak.txt:2"), std::string::npos) << e.what();
    }
    { std::ofstream("empty.txt") << "# nothing\n"; }
    EXPECT_THROW(coord::readTokens("empty.txt"), Error);
    EXPECT_THROW(coord::readTokens("no-such-file.txt"), Error);
}

TEST(Auth, LoopbackAddresses) {
    for (const char* a : {"127.0.0.1:7411", "127.0.0.1:0", "localhost:1", "[::1]:7411",
                          "127.1.2.3:9", "unix:/tmp/x.sock"})
        EXPECT_TRUE(coord::isLoopbackAddress(a)) << a;
    for (const char* a :
         {"0.0.0.0:7411", "[::]:7411", "10.0.0.1:7411", "example.org:7411", "128.0.0.1:1", ":7411"})
        EXPECT_FALSE(coord::isLoopbackAddress(a)) << a;
}
