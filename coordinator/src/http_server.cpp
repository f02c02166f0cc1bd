#include "http_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <httplib.h>
#include <netinet/in.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <type_traits>

#include "http_util.h"
#include "services.h"
#include "tessera/error.h"
#include "tessera/farm/common.h"
#include "tessera/farm/json.h"
#include "tessera/farm/metrics_server.h"
#include "web_assets.h"

namespace tessera::coord {

using json = nlohmann::json;
using grpc::Status;
using grpc::StatusCode;

namespace {

// JSON has no NaN or infinity: those become null, and so does "not known yet" (-1).
json number(double v) { return std::isfinite(v) && v >= 0 ? json(v) : json(nullptr); }

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// "name:port" / "[v6]:port" / "name" -> (name, port or -1); port -2 when it is not a number.
std::pair<std::string, int> splitHostPort(const std::string& hp) {
    std::string host = hp, port;
    if (!hp.empty() && hp[0] == '[') {
        auto close = hp.find(']');
        if (close == std::string::npos) return {hp, -2};
        host = hp.substr(1, close - 1);
        if (close + 1 < hp.size()) {
            if (hp[close + 1] != ':') return {host, -2};
            port = hp.substr(close + 2);
        }
    } else if (auto colon = hp.rfind(':'); colon != std::string::npos) {
        host = hp.substr(0, colon);
        port = hp.substr(colon + 1);
    }
    if (port.empty()) return {lower(host), -1};
    if (port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
        return {lower(host), -2};
    return {lower(host), std::stoi(port)};
}

// A POST body: the dashboard sends a few bytes of JSON.
constexpr size_t kMaxBodyBytes = 64 << 10;

// What an /api/ error that no handler explained means.
std::string errorText(const httplib::Request& req, int status) {
    switch (status) {
        case 404: return fmt::format("no such route {} {}", req.method, req.path);
        case 413:
            return fmt::format("the body of {} {} is too large (at most {} bytes)", req.method,
                               req.path, kMaxBodyBytes);
        case 414: return fmt::format("the URI of {} {} is too long", req.method, req.path);
        case 400:
            if (req.method == "POST")
                return fmt::format(
                    "HTTP 400 for POST {}: its body could not be read (a POST "
                    "needs a JSON body, e.g. {{}})",
                    req.path);
            return fmt::format("HTTP 400 for {} {}: the request is malformed", req.method,
                               req.path);
        default: return fmt::format("HTTP {} for {} {}", status, req.method, req.path);
    }
}

}  // namespace

std::string checkHostHeader(const std::string& hostHeader, const std::string& origin,
                            const std::vector<std::string>& allowed, int port) {
    auto ok = [&](const std::string& hp) {
        auto [host, p] = splitHostPort(hp);
        if (p == -2 || (p >= 0 && p != port)) return false;
        for (const std::string& a : allowed)
            if (lower(a) == host) return true;
        return false;
    };
    if (!ok(hostHeader))
        return fmt::format("this server answers only for {} (Host: '{}')", fmt::join(allowed, ", "),
                           tessera::printable(hostHeader, 100));
    if (!origin.empty()) {
        auto scheme = origin.find("://");
        if (scheme == std::string::npos || !ok(origin.substr(scheme + 3)))
            return fmt::format("requests from the page at '{}' are not accepted",
                               tessera::printable(origin, 100));
    }
    return {};
}

std::string prometheusText(const Coordinator::Metrics& m) {
    farm::PrometheusText w;
    w.family("tessera_jobs", "gauge", "Jobs by state.");
    for (auto s : {v1::JOB_STATE_QUEUED, v1::JOB_STATE_RUNNING, v1::JOB_STATE_PAUSED,
                   v1::JOB_STATE_DONE, v1::JOB_STATE_FAILED, v1::JOB_STATE_CANCELLED}) {
        auto it = m.jobsByState.find(s);
        w.sample("tessera_jobs", "state=" + farm::PrometheusText::label(farm::stateName(s)),
                 std::to_string(it == m.jobsByState.end() ? 0 : it->second));
    }
    w.family("tessera_units", "gauge", "Work units (tile x pass) of all jobs by state.");
    w.sample("tessera_units", "state=\"pending\"", std::to_string(m.unitsPending));
    w.sample("tessera_units", "state=\"leased\"", std::to_string(m.unitsLeased));
    w.sample("tessera_units", "state=\"done\"", std::to_string(m.unitsDone));
    w.gauge("tessera_leases_active", "Leases held by workers now.", int64_t(m.leasesActive));
    w.counter("tessera_lease_expiries_total",
              "Leases that expired without a heartbeat (their units were requeued).",
              m.leaseExpiries);
    w.counter("tessera_duplicates_dropped_total",
              "Late or repeated unit results that were not merged.", m.duplicatesDropped);
    w.counter("tessera_unit_failures_total", "Failed unit attempts reported.", m.failedAttempts);
    w.counter("tessera_invalid_samples_total",
              "NaN, infinite or negative samples dropped by the merge.", m.invalidSamples);
    w.gauge("tessera_workers_registered", "Workers registered since start.",
            int64_t(m.workersRegistered));
    w.gauge("tessera_workers_online", "Workers seen recently.", int64_t(m.workersOnline));
    w.counter("tessera_merges_total", "Tile results merged.", m.merges);
    w.seconds("tessera_merge_seconds_total", "Time spent decoding and merging tile results.",
              m.mergeSeconds);
    w.counter("tessera_tile_bytes_received_total", "Bytes of tile results received.",
              m.tileBytesReceived);
    w.gauge("tessera_storage_failing",
            "1 while the state folder cannot be written (no units are handed out meanwhile).",
            int64_t(m.storageFailing ? 1 : 0));
    w.counter("tessera_storage_errors_total", "Failed writes to the state folder.",
              m.storageErrors);
    w.gauge("tessera_buffer_bytes_reserved",
            "Merge buffer bytes of the queued and running jobs (bounded by --max-memory).",
            int64_t(m.bufferBytesReserved));
    w.gauge("tessera_buffer_bytes_limit", "--max-memory.", int64_t(m.bufferBytesLimit));
    return w.text();
}

// ---- Connections ----
// httplib serves each connection on a fixed pool of threads and waits up to 5 s for every
// read, so a few clients that send their headers a byte at a time hold every thread for as
// long as they like while other requests queue without bound. Here each accepted
// connection gets a thread of its own (up to HttpLimits::maxConnections, and a bound per
// peer address), its request must arrive within HttpLimits::requestSeconds, and httplib
// only parses and routes a request whose line and headers are all there.
namespace http_conn {

using SteadyClock = std::chrono::steady_clock;

// A request's line and headers together, and one line of them: beyond, 431.
constexpr size_t kMaxHeadBytes = 32 << 10;
constexpr size_t kMaxHeaderLine = 8192;
constexpr auto kKeepAlive = std::chrono::seconds(2);   // idle between two requests
constexpr auto kWriteStall = std::chrono::seconds(5);  // a write that makes no progress
constexpr int kMaxRequestsPerConnection = 100;
constexpr int kListenBacklog = 512;
// Threads beyond maxConnections, for the connections that are turned away.
constexpr size_t kSpareThreads = 16;

// Wakes every wait of every connection when the server stops.
class StopSignal {
public:
    StopSignal() : fd_(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {
        if (fd_ < 0) throwError("cannot create an eventfd: {}", std::strerror(errno));
    }
    ~StopSignal() { ::close(fd_); }
    StopSignal(const StopSignal&) = delete;
    StopSignal& operator=(const StopSignal&) = delete;
    void raise() {
        raised_ = true;
        const uint64_t one = 1;
        if (::write(fd_, &one, sizeof one) < 0) spdlog::debug("event=http-stop-signal-failed");
    }
    bool raised() const { return raised_; }
    int fd() const { return fd_; }

private:
    int fd_;
    std::atomic<bool> raised_{false};
};

// Until `fd` is ready for `events` (true), `until` passes or, when `stoppable`, the server
// stops (false).
bool waitFor(int fd, short events, SteadyClock::time_point until, const StopSignal& stop,
             bool stoppable) {
    for (;;) {
        if (stoppable && stop.raised()) return false;
        // Rounded up: a wait cut short of the deadline by the rounding would be taken for a
        // peer that closed (a request cut at its deadline is answered 408, see readHead).
        const auto left =
            std::chrono::ceil<std::chrono::milliseconds>(until - SteadyClock::now()).count();
        if (left <= 0) return false;
        pollfd p[2] = {{fd, events, 0}, {stop.fd(), POLLIN, 0}};
        const int n = ::poll(p, stoppable ? 2 : 1, int(std::min<int64_t>(left, 60000)));
        if (n < 0 && errno != EINTR) return false;
        if (n > 0 && p[0].revents) return true;  // errors and hang-ups too: the call tells
    }
}

void socketAddress(int sock, bool peer, std::string& ip, int& port) {
    sockaddr_storage a{};
    socklen_t len = sizeof a;
    ip.clear();
    port = 0;
    if ((peer ? ::getpeername(sock, reinterpret_cast<sockaddr*>(&a), &len)
              : ::getsockname(sock, reinterpret_cast<sockaddr*>(&a), &len)) != 0)
        return;
    char buf[INET6_ADDRSTRLEN] = {};
    if (a.ss_family == AF_INET) {
        const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
        inet_ntop(AF_INET, &v4->sin_addr, buf, sizeof buf);
        port = ntohs(v4->sin_port);
    } else if (a.ss_family == AF_INET6) {
        const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
        inet_ntop(AF_INET6, &v6->sin6_addr, buf, sizeof buf);
        port = ntohs(v6->sin6_port);
    }
    ip = buf;
}

// One connection's reads and writes, plain or TLS, on its non-blocking socket. Reads end at
// the current request's deadline (or when the server stops); a write may wait kWriteStall
// for each bit of progress.
class ConnStream final : public httplib::Stream {
public:
    ConnStream(int sock, SSL* ssl, const StopSignal& stop) : sock_(sock), ssl_(ssl), stop_(stop) {}

    void setDeadline(SteadyClock::time_point t) { deadline_ = t; }
    bool late() const { return SteadyClock::now() >= deadline_; }
    bool handshake();
    enum class Head { Complete, Closed, Late, TooLarge };
    // Reads up to the end of the request's headers; read() serves those bytes first.
    Head readHead();
    const std::string& head() const { return buf_; }
    size_t headBytes() const { return headEnd_; }
    bool begun() const { return buf_.size() > pos_; }
    // Whether a next request begins before `until`.
    bool awaitRequest(SteadyClock::time_point until) {
        return pos_ < buf_.size() || (ssl_ && SSL_pending(ssl_) > 0) ||
               waitFor(sock_, POLLIN, until, stop_, true);
    }

    bool is_readable() const override {
        return pos_ < buf_.size() || (ssl_ && SSL_pending(ssl_) > 0) ||
               waitFor(sock_, POLLIN, deadline_, stop_, true);
    }
    bool is_writable() const override {
        return waitFor(sock_, POLLOUT, SteadyClock::now() + kWriteStall, stop_, false);
    }
    ssize_t read(char* ptr, size_t size) override {
        if (pos_ < buf_.size()) {
            const size_t n = std::min(size, buf_.size() - pos_);
            std::memcpy(ptr, buf_.data() + pos_, n);
            pos_ += n;
            return ssize_t(n);
        }
        return readSome(ptr, size);
    }
    ssize_t write(const char* ptr, size_t size) override;
    void get_remote_ip_and_port(std::string& ip, int& port) const override {
        socketAddress(sock_, true, ip, port);
    }
    void get_local_ip_and_port(std::string& ip, int& port) const override {
        socketAddress(sock_, false, ip, port);
    }
    socket_t socket() const override { return sock_; }
    // Set once an answer was written before httplib saw the request.
    bool answeredEarly = false;

private:
    ssize_t readSome(char* ptr, size_t size);
    // Until the TLS call that returned `r` may go on (false: it failed or time is up).
    bool awaitTls(int r, SteadyClock::time_point until, bool stoppable) const {
        const int e = SSL_get_error(ssl_, r);
        if (e != SSL_ERROR_WANT_READ && e != SSL_ERROR_WANT_WRITE) return false;
        return waitFor(sock_, e == SSL_ERROR_WANT_READ ? POLLIN : POLLOUT, until, stop_, stoppable);
    }

    int sock_;
    SSL* ssl_;
    const StopSignal& stop_;
    SteadyClock::time_point deadline_ = SteadyClock::now();
    std::string buf_;  // bytes read and not yet consumed from pos_ on
    size_t pos_ = 0, headEnd_ = 0;
};

bool ConnStream::handshake() {
    for (;;) {
        ERR_clear_error();
        const int r = SSL_accept(ssl_);
        if (r == 1) return true;
        if (!awaitTls(r, deadline_, true)) return false;
    }
}

ssize_t ConnStream::readSome(char* ptr, size_t size) {
    size = std::min<size_t>(size, 1 << 20);
    for (;;) {
        if (ssl_) {
            ERR_clear_error();
            const int r = SSL_read(ssl_, ptr, int(size));
            if (r > 0) return r;
            if (SSL_get_error(ssl_, r) == SSL_ERROR_ZERO_RETURN) return 0;
            if (!awaitTls(r, deadline_, true)) return -1;
        } else {
            const ssize_t r = ::recv(sock_, ptr, size, 0);
            if (r >= 0) return r;
            if (errno == EINTR) continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
            if (!waitFor(sock_, POLLIN, deadline_, stop_, true)) return -1;
        }
    }
}

ssize_t ConnStream::write(const char* ptr, size_t size) {
    size = std::min<size_t>(size, 1 << 20);
    for (;;) {
        if (ssl_) {
            ERR_clear_error();
            const int r = SSL_write(ssl_, ptr, int(size));
            if (r > 0) return r;
            if (!awaitTls(r, SteadyClock::now() + kWriteStall, false)) return -1;
        } else {
            const ssize_t r = ::send(sock_, ptr, size, MSG_NOSIGNAL);
            if (r >= 0) return r;
            if (errno == EINTR) continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
            if (!waitFor(sock_, POLLOUT, SteadyClock::now() + kWriteStall, stop_, false)) return -1;
        }
    }
}

ConnStream::Head ConnStream::readHead() {
    buf_.erase(0, pos_);  // what the previous request left is the start of this one
    pos_ = 0;
    size_t lineStart = 0, i = 0;
    char chunk[4096];
    for (;;) {
        for (; i < buf_.size(); ++i) {
            if (buf_[i] != '\n') continue;
            const size_t line = i + 1 - lineStart;
            if (line > kMaxHeaderLine || i + 1 > kMaxHeadBytes) return Head::TooLarge;
            lineStart = i + 1;
            if (line <= 2 && (line == 1 || buf_[i - 1] == '\r')) {
                headEnd_ = lineStart;
                return Head::Complete;
            }
        }
        if (i - lineStart > kMaxHeaderLine || i > kMaxHeadBytes) return Head::TooLarge;
        const ssize_t n = readSome(chunk, sizeof chunk);
        if (n == 0) return Head::Closed;
        if (n < 0) return late() && !stop_.raised() ? Head::Late : Head::Closed;
        buf_.append(chunk, size_t(n));
    }
}

// Whether the request (its head) is a POST, PUT or PATCH that says neither how long its
// body is nor that it is chunked: httplib would read it until the connection closes.
bool bodyWithoutLength(const std::string& head, size_t headBytes) {
    const std::string method = head.substr(0, head.find(' '));
    if (method != "POST" && method != "PUT" && method != "PATCH") return false;
    for (size_t at = head.find('\n'); at != std::string::npos && at < headBytes;
         at = head.find('\n', at + 1)) {
        const size_t colon = head.find(':', at + 1);
        if (colon == std::string::npos || colon > head.find('\n', at + 1)) continue;
        const std::string name = lower(head.substr(at + 1, colon - at - 1));
        if (name == "content-length" || name == "transfer-encoding") return false;
    }
    return true;
}

// An answer written before httplib has seen the request; the connection closes after it.
void answer(ConnStream& s, int status, const char* reason, const std::string& why) {
    s.answeredEarly = true;
    const std::string body =
        json{{"error", why}}.dump(-1, ' ', false, json::error_handler_t::replace);
    const std::string msg = fmt::format(
        "HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nCache-Control: no-store\r\n"
        "Content-Length: {}\r\nConnection: close\r\n\r\n{}",
        status, reason, body.size(), body);
    for (size_t off = 0; off < msg.size();) {
        const ssize_t n = s.write(msg.data() + off, msg.size() - off);
        if (n <= 0) return;
        off += size_t(n);
    }
}

// Connections per peer address and in all.
class ConnectionGate {
public:
    explicit ConnectionGate(const HttpLimits& l) : lim_(l) {}
    // Empty: admitted (release() it later); else why not.
    std::string admit(const std::string& peer) {
        std::lock_guard<std::mutex> g(mu_);
        if (total_ >= lim_.maxConnections)
            return fmt::format(
                "the dashboard holds {} connections, its limit (--http-max-connections): "
                "try again in a moment",
                total_);
        uint32_t& n = perPeer_[peer];
        if (n >= lim_.maxConnectionsPerClient)
            return fmt::format(
                "too many connections from {} (at most {} at once, "
                "--http-max-connections-per-client)",
                peer, lim_.maxConnectionsPerClient);
        ++n;
        ++total_;
        return {};
    }
    // Whether a refusal is logged: the first, then one every 10 s at most; *count receives
    // the refusals since the last one logged.
    bool logRefusal(uint64_t* count) {
        std::lock_guard<std::mutex> g(mu_);
        ++refused_;
        const auto now = SteadyClock::now();
        if (loggedOnce_ && now - lastLog_ < std::chrono::seconds(10)) return false;
        *count = refused_;
        refused_ = 0;
        lastLog_ = now;
        loggedOnce_ = true;
        return true;
    }
    void release(const std::string& peer) {
        std::lock_guard<std::mutex> g(mu_);
        auto it = perPeer_.find(peer);
        if (it != perPeer_.end() && --it->second == 0) perPeer_.erase(it);
        --total_;
    }

private:
    const HttpLimits lim_;
    std::mutex mu_;
    std::map<std::string, uint32_t> perPeer_;
    uint32_t total_ = 0;
    uint64_t refused_ = 0;
    SteadyClock::time_point lastLog_;
    bool loggedOnce_ = false;
};

// httplib's task queue: a thread for every connection, up to `max` at once (later ones wait
// for one); threads idle for a while end.
class ConnectionThreads final : public httplib::TaskQueue {
public:
    explicit ConnectionThreads(size_t max) : max_(max) {}
    void enqueue(std::function<void()> fn) override {
        std::lock_guard<std::mutex> g(mu_);
        for (std::thread::id id : ended_) {
            threads_[id].join();
            threads_.erase(id);
        }
        ended_.clear();
        jobs_.push_back(std::move(fn));
        if (jobs_.size() > idle_ && threads_.size() < max_) {
            std::thread t([this] { run(); });
            const std::thread::id id = t.get_id();
            threads_.emplace(id, std::move(t));
        }
        cv_.notify_one();
    }
    void shutdown() override {
        std::map<std::thread::id, std::thread> all;
        {
            std::lock_guard<std::mutex> g(mu_);
            stopping_ = true;
            all.swap(threads_);
        }
        cv_.notify_all();
        for (auto& [id, t] : all) t.join();
    }

private:
    void run() {
        std::unique_lock<std::mutex> lk(mu_);
        for (;;) {
            ++idle_;
            const bool woken = cv_.wait_for(lk, std::chrono::seconds(30),
                                            [&] { return !jobs_.empty() || stopping_; });
            --idle_;
            if (jobs_.empty()) {
                if (!woken && !stopping_) ended_.push_back(std::this_thread::get_id());
                if (!woken || stopping_) return;
                continue;
            }
            std::function<void()> fn = std::move(jobs_.front());
            jobs_.pop_front();
            lk.unlock();
            fn();
            lk.lock();
        }
    }

    const size_t max_;
    std::mutex mu_;
    std::condition_variable cv_;
    std::deque<std::function<void()>> jobs_;
    std::map<std::thread::id, std::thread> threads_;
    std::vector<std::thread::id> ended_;
    size_t idle_ = 0;
    bool stopping_ = false;
};

// Before a close with unread bytes (which would reset the connection and could lose the
// answer just written): reads what the client still sends, for a short while.
void drain(int sock) {
    ::shutdown(sock, SHUT_WR);
    char sink[4096];
    size_t total = 0;
    const auto until = SteadyClock::now() + std::chrono::milliseconds(500);
    for (pollfd p{sock, POLLIN, 0}; total < (1u << 20);) {
        const auto left =
            std::chrono::duration_cast<std::chrono::milliseconds>(until - SteadyClock::now())
                .count();
        if (left <= 0 || ::poll(&p, 1, int(left)) <= 0) return;
        const ssize_t n = ::recv(sock, sink, sizeof sink, MSG_DONTWAIT);
        if (n <= 0 && !(n < 0 && (errno == EAGAIN || errno == EINTR))) return;
        if (n > 0) total += size_t(n);
    }
}

// A connection over the bounds: told so at once (over TLS, which needs a handshake first,
// just closed). What it sent already is read so that the close does not reset the answer.
void turnAway(int sock, bool tls, const std::string& why) {
    if (!tls) {
        const std::string body = json{{"error", why}}.dump();
        const std::string msg = fmt::format(
            "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
            "Content-Length: {}\r\nConnection: close\r\nRetry-After: 1\r\n\r\n{}",
            body.size(), body);
        if (::send(sock, msg.data(), msg.size(), MSG_NOSIGNAL | MSG_DONTWAIT) > 0) {
            ::shutdown(sock, SHUT_WR);
            pollfd p{sock, POLLIN, 0};
            char sink[4096];
            if (::poll(&p, 1, 50) > 0)
                while (::recv(sock, sink, sizeof sink, MSG_DONTWAIT) > 0) {
                }
        }
    }
    ::close(sock);
}

using RequestHandler = std::function<bool(httplib::Stream&, bool last, bool& closed)>;

// What every connection of one server shares.
struct HttpConnections {
    explicit HttpConnections(const HttpLimits& l) : limits(l), gate(l) {}
    const HttpLimits limits;
    ConnectionGate gate;
    StopSignal stop;

    // Serves one accepted connection until it closes, then closes it.
    void serve(int sock, SSL_CTX* tls, const RequestHandler& handle);

private:
    void requests(ConnStream& strm, const RequestHandler& handle);
};

void HttpConnections::serve(int sock, SSL_CTX* tls, const RequestHandler& handle) {
    std::string peer;
    int peerPort = 0;
    socketAddress(sock, true, peer, peerPort);
    if (std::string why = gate.admit(peer); !why.empty()) {
        if (uint64_t n = 0; gate.logRefusal(&n))
            spdlog::warn("event=http-turned-away peer={} refused={} reason=\"{}\"", peer, n, why);
        return turnAway(sock, tls != nullptr, why);
    }
    ::fcntl(sock, F_SETFL, ::fcntl(sock, F_GETFL) | O_NONBLOCK);
    SSL* ssl = tls ? SSL_new(tls) : nullptr;
    if (ssl) SSL_set_fd(ssl, sock);
    if (tls && !ssl) spdlog::error("event=http-tls-failed peer={} reason=\"SSL_new failed\"", peer);
    if (!tls || ssl) {
        ConnStream strm(sock, ssl, stop);
        strm.setDeadline(SteadyClock::now() +
                         std::chrono::duration_cast<SteadyClock::duration>(
                             std::chrono::duration<double>(limits.requestSeconds)));
        if (!ssl || strm.handshake()) {
            requests(strm, handle);
            if (ssl) SSL_shutdown(ssl);
            if (strm.answeredEarly) drain(sock);
        }
    }
    if (ssl) SSL_free(ssl);
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    gate.release(peer);
}

void HttpConnections::requests(ConnStream& strm, const RequestHandler& handle) {
    const auto budget = std::chrono::duration_cast<SteadyClock::duration>(
        std::chrono::duration<double>(limits.requestSeconds));
    for (int n = 0; n < kMaxRequestsPerConnection; ++n) {
        if (n > 0) {
            if (!strm.awaitRequest(SteadyClock::now() + kKeepAlive)) return;
            strm.setDeadline(SteadyClock::now() + budget);
        }
        switch (strm.readHead()) {
            case ConnStream::Head::Complete: break;
            case ConnStream::Head::Closed: return;
            case ConnStream::Head::Late:
                if (strm.begun())
                    answer(strm, 408, "Request Timeout",
                           fmt::format("the request did not arrive within {} s "
                                       "(--http-request-seconds)",
                                       limits.requestSeconds));
                return;
            case ConnStream::Head::TooLarge:
                return answer(strm, 431, "Request Header Fields Too Large",
                              fmt::format("the request's header is too large: at most {} bytes "
                                          "a line and {} in all",
                                          kMaxHeaderLine, kMaxHeadBytes));
        }
        if (bodyWithoutLength(strm.head(), strm.headBytes()))
            return answer(strm, 411, "Length Required",
                          "a POST needs a body with its Content-Length, e.g. {}");
        bool closed = false;
        const bool last = n + 1 == kMaxRequestsPerConnection || stop.raised();
        if (!handle(strm, last, closed) || closed) return;
    }
}

// httplib's server (plain or TLS) with the connections served above.
template <class Base>
class GuardedServer final : public Base {
public:
    template <class... Args>
    explicit GuardedServer(HttpConnections& conns, Args&&... args)
        : Base(std::forward<Args>(args)...), conns_(conns) {}

private:
    bool process_and_close_socket(socket_t sock) override {
        SSL_CTX* tls = nullptr;
        if constexpr (std::is_same_v<Base, httplib::SSLServer>) tls = this->ssl_context();
        conns_.serve(sock, tls, [this](httplib::Stream& s, bool last, bool& closed) {
            return this->process_request(s, last, closed, nullptr);
        });
        return true;
    }

    HttpConnections& conns_;
};

}  // namespace http_conn

struct HttpServer::Impl {
    Coordinator& coord;
    HttpOptions opts;
    http_conn::HttpConnections conns;
    std::unique_ptr<httplib::Server> server;
    httplib::Server& svr;
    std::thread thread;
    int port = 0;
    bool stopped = false;

    static std::unique_ptr<httplib::Server> make(const HttpOptions& o,
                                                 http_conn::HttpConnections& conns) {
        if (o.certFile.empty() && o.keyFile.empty())
            return std::make_unique<http_conn::GuardedServer<httplib::Server>>(conns);
        if (o.certFile.empty() || o.keyFile.empty())
            throwError("HTTPS needs both a certificate and a key");
        auto s = std::make_unique<http_conn::GuardedServer<httplib::SSLServer>>(
            conns, o.certFile.c_str(), o.keyFile.c_str(),
            o.clientCaFile.empty() ? nullptr : o.clientCaFile.c_str());
        if (!s->is_valid())
            throwError(
                "cannot serve HTTPS with certificate {} and key {}{} (unreadable, or "
                "not a matching PEM pair?)",
                o.certFile, o.keyFile,
                o.clientCaFile.empty() ? "" : " and client CA " + o.clientCaFile);
        return s;
    }

    Impl(Coordinator& c, HttpOptions o)
        : coord(c),
          opts(std::move(o)),
          conns(opts.limits),
          server(make(opts, conns)),
          svr(*server) {}

    // Every /api/ request passes here before its handler.
    // For ChangeJob, `jobId` names the job (empty: the route's, req.matches[1]).
    bool allowed(const httplib::Request& req, httplib::Response& res, HttpAccess access,
                 const std::string& jobId = "") {
        if (access != HttpAccess::Read) {
            // A page on another origin can POST a form but not a JSON body without a CORS
            // preflight, which this server never grants: this keeps cross-site requests out
            // even when no tokens are configured.
            const std::string ct = req.get_header_value("Content-Type");
            if (ct.rfind("application/json", 0) != 0) {
                sendJson(res, json{{"error", "POST bodies must be application/json"}}, 415);
                return false;
            }
        }
        const std::string authorization = req.get_header_value("Authorization");
        Status s = opts.check
                       ? opts.check(authorization, access == HttpAccess::Read ? HttpAccess::Read
                                                                              : HttpAccess::Write)
                       : Status::OK;
        if (s.ok() && access == HttpAccess::ChangeJob && opts.jobCheck)
            s = opts.jobCheck(authorization, jobId.empty() ? std::string(req.matches[1]) : jobId);
        if (s.ok()) return true;
        if (s.error_code() == StatusCode::UNAUTHENTICATED)
            res.set_header("WWW-Authenticate", "Bearer");
        sendError(res, s);
        return false;
    }

    // The job routes' pattern: the id is the first match.
    static constexpr const char* kJobPath = R"(/api/jobs/([A-Za-z0-9._-]+))";

    void routes() {
        checkHosts();
        staticRoutes();
        jobListRoutes();
        jobImageRoutes();
        changeRoutes();
        errorHandlers();
    }

    // Refuses a request whose Host (or Origin) names no allowed host.
    void checkHosts() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        svr.set_pre_routing_handler([this](Req req, Res res) {
            if (opts.allowedHosts.empty()) return httplib::Server::HandlerResponse::Unhandled;
            // Browsers send Origin with every POST (and cross-origin GETs); other clients none.
            std::string why =
                checkHostHeader(req.get_header_value("Host"), req.get_header_value("Origin"),
                                opts.allowedHosts, port);
            if (why.empty()) return httplib::Server::HandlerResponse::Unhandled;
            spdlog::warn("event=http-refused path={} reason=\"{}\"", req.path, why);
            sendJson(res, json{{"error", why}}, 403);
            return httplib::Server::HandlerResponse::Handled;
        });
    }

    // The dashboard's page and scripts.
    void staticRoutes() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        for (size_t i = 0; i < kWebAssetCount; ++i) {
            const WebAsset& a = kWebAssets[i];
            auto serve = [&a](Req, Res res) {
                res.set_header("Cache-Control", "no-cache");
                res.set_header("X-Content-Type-Options", "nosniff");
                res.set_header("Content-Security-Policy",
                               "default-src 'self'; img-src 'self' blob:; frame-ancestors 'none'");
                res.set_content(reinterpret_cast<const char*>(a.data), a.size, a.mime);
            };
            svr.Get(a.path, serve);
            if (std::string(a.path) == "/index.html") svr.Get("/", serve);
        }
    }

    // /metrics, the job list and one job.
    void jobListRoutes() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        const std::string job = kJobPath;
        svr.Get("/metrics", [this](Req, Res res) {
            res.set_header("Cache-Control", "no-store");
            res.set_content(prometheusText(coord.metrics()), "text/plain; version=0.0.4");
        });

        svr.Get("/api/jobs", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            // Pages as ListJobs: ?limit=N (at most 1000) &page_token=T (next_page_token).
            uint32_t limit = 0;
            if (req.has_param("limit")) {
                const std::string v = req.get_param_value("limit");
                if (v.empty() || v.size() > 6 ||
                    v.find_first_not_of("0123456789") != std::string::npos)
                    return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                                 "limit must be a number of jobs"));
                limit = uint32_t(std::stoul(v));
            }
            const std::string token = req.get_param_value("page_token");
            if (Status t = checkPageToken(token); !t.ok()) return sendError(res, t);
            std::string next;
            json arr = json::array();
            for (const auto& j : coord.listJobs(limit, token, &next))
                arr.push_back(farm::jobJson(j));
            sendJson(res, json{{"jobs", arr}, {"next_page_token", next}});
        });

        svr.Get(job, [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            v1::JobInfo info;
            Status s = coord.getJob(req.matches[1], &info);
            if (!s.ok()) return sendError(res, s);
            sendJson(res, farm::jobJson(info));
        });
    }

    // A job's preview, tiles and convergence.
    void jobImageRoutes() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        const std::string job = kJobPath;
        svr.Get(job + "/image.png", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            float exposure = 0;
            if (req.has_param("exposure")) {
                const std::string v = req.get_param_value("exposure");
                char* end = nullptr;
                exposure = std::strtof(v.c_str(), &end);
                if (v.empty() || *end || !std::isfinite(exposure) || std::fabs(exposure) > 20)
                    return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                                 "exposure must be a number of stops in "
                                                 "[-20, 20]"));
            }
            std::string png;
            uint64_t spp = 0;
            Status s = coord.preview(req.matches[1], exposure, &png, &spp);
            if (!s.ok()) return sendError(res, s);
            res.set_header("Cache-Control", "no-store");
            res.set_header("X-Tessera-Spp", std::to_string(spp));
            res.set_content(png, "image/png");
        });

        svr.Get(job + "/tiles", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            std::vector<Coordinator::TileStat> tiles;
            Status s = coord.tileStats(req.matches[1], &tiles);
            if (!s.ok()) return sendError(res, s);
            json arr = json::array();
            for (const auto& t : tiles)
                arr.push_back(json{{"x0", t.rect.x0},
                                   {"y0", t.rect.y0},
                                   {"x1", t.rect.x1},
                                   {"y1", t.rect.y1},
                                   {"spp", t.spp},
                                   {"passes", t.passes},
                                   {"rel_mse", number(t.relMse)}});
            sendJson(res, json{{"tiles", arr}});
        });

        svr.Get(job + "/convergence", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            std::vector<Coordinator::ConvergencePoint> pts;
            Status s = coord.convergence(req.matches[1], &pts);
            if (!s.ok()) return sendError(res, s);
            json arr = json::array();
            for (const auto& p : pts)
                arr.push_back(
                    json{{"seconds", p.seconds},
                         {"spp", p.spp},
                         {"error_estimate", number(p.errorEstimate)},
                         {"estimate_reliable",
                          p.estimateReliable < 0 ? json(nullptr) : json(p.estimateReliable == 1)},
                         {"rel_mse", number(p.relMse)}});
            sendJson(res, json{{"points", arr}});
        });
    }

    // Cancel and priority, the workers, the operations and unit logs.
    void changeRoutes() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        const std::string job = kJobPath;
        svr.Post(job + "/cancel", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::ChangeJob)) return;
            v1::JobState state;
            Status s = coord.cancel(req.matches[1], &state);
            if (!s.ok()) return sendError(res, s);
            sendJson(res,
                     json{{"id", std::string(req.matches[1])}, {"state", farm::stateName(state)}});
        });

        svr.Post(job + "/priority", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::ChangeJob)) return;
            json body = json::parse(req.body, nullptr, /*allow_exceptions=*/false);
            if (!body.is_object() || !body.contains("priority") ||
                !body["priority"].is_number_integer())
                return sendError(res, Status(StatusCode::INVALID_ARGUMENT,
                                             "the body must be {\"priority\": INTEGER}"));
            const int64_t p = body["priority"].get<int64_t>();
            if (p < std::numeric_limits<int32_t>::min() || p > std::numeric_limits<int32_t>::max())
                return sendError(
                    res, Status(StatusCode::INVALID_ARGUMENT, "priority out of the 32-bit range"));
            v1::JobInfo info;
            Status s = coord.setPriority(req.matches[1], int(p), &info);
            if (!s.ok()) return sendError(res, s);
            sendJson(res, farm::jobJson(info));
        });

        svr.Get("/api/workers", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            const double now = farm::nowUnix();
            json arr = json::array();
            for (const auto& w : coord.listWorkers()) arr.push_back(farm::workerJson(w, now));
            sendJson(res, json{{"workers", arr}});
        });

        addOperationRoutes(svr, coord,
                           [this](Req req, Res res, HttpAccess access, const std::string& job) {
                               return allowed(req, res, access, job);
                           });
        addUnitLogRoutes(svr, coord,
                         [this](Req req, Res res, HttpAccess access, const std::string& job) {
                             return allowed(req, res, access, job);
                         });
    }

    // Errors, exceptions and the request log.
    void errorHandlers() {
        using Req = const httplib::Request&;
        using Res = httplib::Response&;
        // Unknown routes under /api/ answer JSON too, so the page can show the message.
        svr.set_error_handler([](Req req, Res res) {
            if (req.path.rfind("/api/", 0) != 0 || !res.body.empty()) return;
            sendJson(res, json{{"error", errorText(req, res.status)}}, res.status);
        });
        svr.set_exception_handler([](Req req, Res res, std::exception_ptr ep) {
            std::string what = "unknown error";
            try {
                std::rethrow_exception(ep);
            } catch (const std::exception& e) {
                what = e.what();
            } catch (...) {
            }
            spdlog::error("event=http-error path={} error={}", req.path, what);
            sendJson(res, json{{"error", what}}, 500);
        });
        svr.set_logger([](Req req, const httplib::Response& res) {
            spdlog::debug("event=http method={} path={} status={}", req.method, req.path,
                          res.status);
        });
    }
};

HttpServer::HttpServer(Coordinator& coord, HttpOptions opts)
    : impl_(std::make_unique<Impl>(coord, std::move(opts))) {
    auto [host, port] = farm::parseHostPort(impl_->opts.listen, "--http-listen");
    impl_->routes();
    // httplib's default adds SO_REUSEPORT, which lets a second coordinator bind the same
    // port and silently take half the requests: only SO_REUSEADDR (fast restarts).
    impl_->svr.set_payload_max_length(kMaxBodyBytes);
    const size_t threads = size_t(impl_->opts.limits.maxConnections) + http_conn::kSpareThreads;
    impl_->svr.new_task_queue = [threads] { return new http_conn::ConnectionThreads(threads); };
    socket_t listening = INVALID_SOCKET;
    impl_->svr.set_socket_options([&listening](socket_t sock) {
        int yes = 1;
        setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
        listening = sock;
    });
    if (port == 0) {
        impl_->port = impl_->svr.bind_to_any_port(host);
        if (impl_->port <= 0) throwError("cannot listen for HTTP on {}", impl_->opts.listen);
    } else {
        if (!impl_->svr.bind_to_port(host, port))
            throwError("cannot listen for HTTP on {} (in use, or not an address of this host?)",
                       impl_->opts.listen);
        impl_->port = port;
    }
    // httplib listens with a backlog of 5: a burst of connections beyond it has its SYNs
    // dropped and retried a second later. Listening again only widens the queue.
    if (listening != INVALID_SOCKET) ::listen(listening, http_conn::kListenBacklog);
    impl_->thread = std::thread([this] { impl_->svr.listen_after_bind(); });
    // httplib's stop() only takes effect once the accept loop runs: wait for it, so that a
    // stop right after start cannot leave the thread serving forever.
    while (!impl_->svr.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

HttpServer::~HttpServer() { stop(); }

std::unique_ptr<HttpServer> startHttpServer(Coordinator& coord, const std::string& listen,
                                            const Authenticator& auth, const ServerTls& tls,
                                            const HttpLimits& limits) {
    if (!auth.enabled() && !isLoopbackAddress(listen))
        throwError(
            "--http-listen {} is reachable from other machines: configure tokens "
            "(--client-token-file and --worker-token-file, or $TESSERA_CLIENT_TOKEN and "
            "$TESSERA_WORKER_TOKEN), or listen on 127.0.0.1",
            listen);
    HttpOptions o;
    o.listen = listen;
    o.certFile = tls.certFile;
    o.keyFile = tls.keyFile;
    o.clientCaFile = tls.clientCaFile;
    o.limits = limits;
    o.check = [&auth](const std::string& authorization, HttpAccess) {
        // The dashboard reads and cancels like the `tessera` client: the client role both ways.
        return auth.check(Role::Client, authorization);
    };
    o.jobCheck = [&auth, &coord](const std::string& authorization, const std::string& id) {
        v1::JobInfo info;
        if (!auth.enabled() || !coord.getJob(id, &info).ok()) return Status::OK;
        return Authenticator::mayChange(auth.caller(authorization), info.owner(), id);
    };
    // With tokens a rebound page cannot authenticate; without, only loopback names pass.
    if (!auth.enabled()) {
        o.allowedHosts = {"localhost", "127.0.0.1", "::1"};
        const std::string host = hostOf(listen);
        if (!host.empty() &&
            std::find(o.allowedHosts.begin(), o.allowedHosts.end(), host) == o.allowedHosts.end())
            o.allowedHosts.push_back(host);
    }
    auto http = std::make_unique<HttpServer>(coord, std::move(o));
    spdlog::info("event=http-listening address={} port={} tls={} auth={}", listen, http->port(),
                 tls.enabled() ? "on" : "off", auth.enabled() ? "tokens" : "off");
    return http;
}

int HttpServer::port() const { return impl_->port; }

void HttpServer::stop() {
    if (impl_->stopped) return;
    impl_->stopped = true;
    impl_->conns.stop.raise();  // idle and unfinished connections end; answers are written
    impl_->svr.stop();
    if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace tessera::coord
