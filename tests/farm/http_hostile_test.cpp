// The dashboard's HTTP port against hostile peers: slow clients, odd Host headers, oversized
// headers and bad parameters, over raw sockets against a coordinator on loopback.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <thread>

#include "auth.h"
#include "hostile_fixture.h"
#include "http_server.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

// A TCP connection to 127.0.0.1:port from the loopback address `from` (every 127.x.y.z is
// this machine: distinct peers for the server). -1 when it cannot connect.
int connectFrom(int port, const char* from = "127.0.0.1") {
    int s = ::socket(AF_INET, SOCK_STREAM, 0);
    if (s < 0) return -1;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, from, &a.sin_addr);
    if (::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        ::close(s);
        return -1;
    }
    a.sin_port = htons(uint16_t(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    if (::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
        ::close(s);
        return -1;
    }
    timeval tv{30, 0};  // a bound on waiting, never a measurement
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    setsockopt(s, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    return s;
}

bool sendAll(int s, const std::string& bytes) {
    size_t off = 0;
    while (off < bytes.size()) {
        ssize_t n = ::send(s, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
        if (n <= 0) return false;
        off += size_t(n);
    }
    return true;
}

struct HttpAnswer {
    int status = 0;  // 0: no answer (closed, reset or timed out)
    std::string body;
};

// Sends `request` (with "Connection: close") and reads the whole answer.
HttpAnswer askHttp(int port, const std::string& request, const char* from = "127.0.0.1") {
    HttpAnswer a;
    int s = connectFrom(port, from);
    if (s < 0) return a;
    if (sendAll(s, request)) {
        std::string got;
        char buf[4096];
        for (ssize_t n; (n = ::recv(s, buf, sizeof buf, 0)) > 0;) got.append(buf, size_t(n));
        if (got.rfind("HTTP/1.1 ", 0) == 0 && got.size() > 12) {
            a.status = std::atoi(got.c_str() + 9);
            auto end = got.find("\r\n\r\n");
            if (end != std::string::npos) a.body = got.substr(end + 4);
        }
    }
    ::close(s);
    return a;
}

std::string getRequest(const std::string& path, int port, const std::string& extra = "") {
    return "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
           "\r\nConnection: close\r\n" + extra + "\r\n";
}

}  // namespace

class HttpHostileTest : public HostileTest {
protected:
    void startHttp() {
        start();
        http_ = startHttpServer(*coord_, "127.0.0.1:0", Authenticator::off(), ServerTls{});
        port_ = http_->port();
    }
    void TearDown() override {
        if (http_) http_->stop();
        http_.reset();
        HostileTest::TearDown();
    }
    std::unique_ptr<HttpServer> http_;
    int port_ = 0;
};

namespace {}  // namespace

// Two hundred connections that send their headers a byte at a time, never finishing, used
// to hold every thread of the HTTP server (each read may wait 5 s, and each byte starts the
// wait again) while every other request waited in an unbounded queue.
TEST_F(HttpHostileTest, SlowClientsLeaveTheDashboardAnswering) {
    startHttp();
    submitOk(spec());
    std::vector<int> slow;
    for (int i = 0; i < 200; ++i) {
        int s = connectFrom(port_);
        if (s < 0) break;
        slow.push_back(s);
    }
    ASSERT_EQ(slow.size(), 200u);
    std::atomic<bool> done{false};
    std::thread dribble;
    struct Join {
        std::atomic<bool>& done;
        std::thread& t;
        ~Join() {
            done = true;
            if (t.joinable()) t.join();
        }
    } join{done, dribble};
    dribble = std::thread([&] {
        const std::string head = "GET /api/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
        for (size_t i = 0; !done && i < 600; ++i) {  // about a minute, unless told to stop
            for (int s : slow)
                ::send(s, i < head.size() ? &head[i] : "a", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
            std::this_thread::sleep_for(100ms);
        }
    });
    std::this_thread::sleep_for(500ms);  // every slow connection has begun its request

    // Another address is served meanwhile: the slow ones cost it nothing.
    HttpAnswer a = askHttp(port_, getRequest("/api/jobs", port_), "127.0.0.2");
    EXPECT_EQ(a.status, 200) << a.body;
    json j = json::parse(a.body, nullptr, false);
    EXPECT_TRUE(j.is_object() && j["jobs"].size() == 1u) << a.body;

    // The slow clients' own address too, once they have been cut off or refused.
    HttpAnswer same;
    for (auto end = std::chrono::steady_clock::now() + 60s;
         same.status != 200 && std::chrono::steady_clock::now() < end;) {
        same = askHttp(port_, getRequest("/api/jobs", port_));
        if (same.status != 200) std::this_thread::sleep_for(1s);
    }
    EXPECT_EQ(same.status, 200) << same.body;

    // gRPC is another port and other threads.
    v1::ListJobsReply rep;
    auto c = ctx();
    EXPECT_TRUE(client_->ListJobs(c.get(), v1::ListJobsRequest(), &rep).ok());
    done = true;
    dribble.join();
    for (int s : slow) ::close(s);
}

// Over the per-address bound a connection is answered at once, saying why.
TEST_F(HttpHostileTest, ConnectionsBeyondTheBoundPerAddressAreRefusedAtOnce) {
    startHttp();
    std::vector<int> held;
    for (int i = 0; i < 64; ++i) held.push_back(connectFrom(port_, "127.0.0.3"));
    HttpAnswer a;
    for (int i = 0; i < 30 && a.status == 0; ++i)
        a = askHttp(port_, getRequest("/", port_), "127.0.0.3");
    EXPECT_EQ(a.status, 503);
    EXPECT_NE(a.body.find("too many connections from 127.0.0.3"), std::string::npos) << a.body;
    for (int s : held) ::close(s);
}

// A request that does not finish arriving in time is answered 408 and closed.
TEST_F(HttpHostileTest, ARequestThatNeverEndsIsCutOff) {
    startHttp();
    int s = connectFrom(port_);
    ASSERT_GE(s, 0);
    ASSERT_TRUE(sendAll(s, "GET /api/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\n"));
    std::string got;
    char buf[4096];
    for (ssize_t n; (n = ::recv(s, buf, sizeof buf, 0)) > 0;) got.append(buf, size_t(n));
    ::close(s);
    EXPECT_EQ(got.rfind("HTTP/1.1 408", 0), 0u) << got;
    EXPECT_NE(got.find("did not arrive within"), std::string::npos) << got;
}

TEST_F(HttpHostileTest, ANonAsciiHostIsRefusedLikeAnyOtherHost) {
    startHttp();
    HttpAnswer a =
        askHttp(port_, "GET /api/jobs HTTP/1.1\r\nHost: h\xc3\xa9st\xff:" + std::to_string(port_) +
                           "\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(a.status, 403) << a.body;
    json j = json::parse(a.body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << a.body;
    EXPECT_NE(j["error"].get<std::string>().find("answers only for"), std::string::npos) << a.body;
}

TEST_F(HttpHostileTest, AnOversizedHeaderIsNamed) {
    startHttp();
    HttpAnswer a = askHttp(
        port_, getRequest("/api/jobs", port_, "X-Big: " + std::string(20000, 'a') + "\r\n"));
    EXPECT_EQ(a.status, 431) << a.body;
    EXPECT_NE(a.body.find("header"), std::string::npos) << a.body;
    EXPECT_NE(a.body.find("too large"), std::string::npos) << a.body;
    EXPECT_EQ(a.body.find("POST"), std::string::npos) << a.body;
    // Many headers that are small one by one are too large together.
    std::string many;
    for (int i = 0; i < 400; ++i)
        many += "X-H" + std::to_string(i) + ": " + std::string(100, 'b') + "\r\n";
    a = askHttp(port_, getRequest("/api/jobs", port_, many));
    EXPECT_EQ(a.status, 431) << a.body;
}

TEST_F(HttpHostileTest, APostWithoutABodySaysSo) {
    startHttp();
    std::string req =
        "POST /api/jobs/x/cancel HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) +
        "\r\nContent-Type: application/json\r\nConnection: close\r\n\r\n";
    HttpAnswer a = askHttp(port_, req);
    EXPECT_EQ(a.status, 411) << a.body;
    EXPECT_NE(a.body.find("a POST needs a body"), std::string::npos) << a.body;
}

TEST_F(HttpHostileTest, AGarbagePageTokenIsRefused) {
    startHttp();
    submitOk(spec());
    for (const char* t : {"zzz", "12x", "-1", "99999999999999999999999"}) {
        HttpAnswer a = askHttp(port_, getRequest(std::string("/api/jobs?page_token=") + t, port_));
        EXPECT_EQ(a.status, 400) << t << ": " << a.body;
        EXPECT_NE(a.body.find("page_token"), std::string::npos) << a.body;
    }
    HttpAnswer a = askHttp(port_, getRequest("/api/jobs?page_token=", port_));
    EXPECT_EQ(a.status, 200) << a.body;
}
