#include "auth.h"

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netdb.h>
#include <netinet/in.h>
#include <openssl/crypto.h>
#include <openssl/sha.h>
#include <sys/socket.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "tessera/error.h"
#include "tessera/farm/security.h"

namespace tessera::coord {

using grpc::Status;
using grpc::StatusCode;

namespace {

constexpr size_t kMinTokenLength = 16;

std::array<unsigned char, 32> hashOf(std::string_view s) {
    std::array<unsigned char, 32> h{};
    SHA256(reinterpret_cast<const unsigned char*>(s.data()), s.size(), h.data());
    return h;
}

std::string trim(const std::string& s) {
    size_t b = s.find_first_not_of(" \t\r\n"), e = s.find_last_not_of(" \t\r\n");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

}  // namespace

const Authenticator& Authenticator::off() {
    static const Authenticator none;
    return none;
}

const char* roleName(Role r) { return r == Role::Client ? "client" : "worker"; }

void checkTokenStrength(const std::string& token, const std::string& where) {
    if (token.size() < kMinTokenLength)
        throwError(
            "{}: a token must have at least {} characters (this one has {}); make one with "
            "`openssl rand -hex 32`",
            where, kMinTokenLength, token.size());
    for (char c : token)
        if (c <= ' ' || c == 0x7f)
            throwError("{}: a token cannot contain spaces or control characters", where);
}

std::vector<std::string> readTokens(const std::string& path) {
    std::ifstream in(path);
    if (!in) throwError("cannot read the token file '{}'", path);
    std::vector<std::string> out;
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        line = trim(line);
        if (line.empty() || line[0] == '#') continue;
        checkTokenStrength(line, fmt::format("{}:{}", path, n));
        out.push_back(line);
    }
    if (out.empty()) throwError("the token file '{}' holds no token", path);
    return out;
}

Authenticator::Authenticator(const std::vector<std::string>& clientTokens,
                             const std::vector<std::string>& workerTokens,
                             const std::vector<std::string>& adminTokens) {
    for (const auto& t : clientTokens) client_.push_back(hashOf(t));
    for (const auto& t : workerTokens) worker_.push_back(hashOf(t));
    for (const auto& t : adminTokens) admin_.push_back(hashOf(t));
    enabled_ = !client_.empty() || !worker_.empty() || !admin_.empty();
}

namespace {

// Looks at every token, so the time taken says nothing about which one (if any) matched.
bool anyMatches(const std::vector<std::array<unsigned char, 32>>& tokens,
                const std::array<unsigned char, 32>& h) {
    int match = 0;
    for (const auto& a : tokens) match |= CRYPTO_memcmp(a.data(), h.data(), h.size()) == 0;
    return match != 0;
}

std::string fingerprint(std::string_view authorization) {
    const auto h = hashOf(authorization);
    std::string id = "token-";
    for (int i = 0; i < 6; ++i) id += fmt::format("{:02x}", h[i]);
    return id;
}

constexpr std::string_view kScheme = "Bearer ";

}  // namespace

Status Authenticator::check(Role role, std::string_view authorization) const {
    if (!enabled_) return Status::OK;
    const bool accepted =
        role == Role::Client ? !client_.empty() || !admin_.empty() : !worker_.empty();
    if (!accepted)
        return Status(StatusCode::PERMISSION_DENIED,
                      fmt::format("this coordinator accepts no {} token: {} calls are disabled",
                                  roleName(role), roleName(role)));
    if (authorization.empty())
        return Status(
            StatusCode::UNAUTHENTICATED,
            fmt::format("a {} token is required (authorization: Bearer <token>)", roleName(role)));
    if (authorization.substr(0, kScheme.size()) != kScheme)
        return Status(StatusCode::UNAUTHENTICATED,
                      "the authorization header is not 'Bearer <token>'");
    const auto h = hashOf(authorization.substr(kScheme.size()));
    const bool client = anyMatches(client_, h), worker = anyMatches(worker_, h),
               admin = anyMatches(admin_, h);
    if (role == Role::Client ? client || admin : worker) return Status::OK;
    if (role == Role::Client && worker)
        return Status(StatusCode::PERMISSION_DENIED, "a worker token cannot make client calls");
    if (role == Role::Worker && (client || admin))
        return Status(
            StatusCode::PERMISSION_DENIED,
            fmt::format("a{} token cannot make worker calls", admin ? "n admin" : " client"));
    return Status(StatusCode::UNAUTHENTICATED,
                  fmt::format("the {} token is not valid", roleName(role)));
}

Status Authenticator::check(const grpc::ServerContext* ctx, Role role) const {
    if (!enabled_) return Status::OK;
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    std::string_view v;
    if (it != md.end()) v = std::string_view(it->second.data(), it->second.size());
    return check(role, v);
}

std::string Authenticator::clientId(const grpc::ServerContext* ctx) const { return caller(ctx).id; }

Authenticator::Caller Authenticator::caller(std::string_view authorization) const {
    if (!enabled_) return {"local", true};
    if (authorization.empty()) return {"anonymous", false};
    const bool admin = authorization.substr(0, kScheme.size()) == kScheme &&
                       anyMatches(admin_, hashOf(authorization.substr(kScheme.size())));
    return {fingerprint(authorization), admin};
}

Authenticator::Caller Authenticator::caller(const grpc::ServerContext* ctx) const {
    if (!enabled_) return {"local", true};
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    if (it == md.end()) return caller(std::string_view());
    return caller(std::string_view(it->second.data(), it->second.size()));
}

Status Authenticator::mayChange(const Caller& who, const std::string& owner,
                                const std::string& jobId) {
    if (who.admin || who.id == owner) return Status::OK;
    return Status(StatusCode::PERMISSION_DENIED,
                  fmt::format("job {} belongs to {}, not to you ({}): only its owner or an admin "
                              "token (--admin-token-file) may change it",
                              jobId, owner.empty() ? "no one" : owner, who.id));
}

std::string hostOf(const std::string& listen) {
    std::string host = listen;
    if (!host.empty() && host[0] == '[') {
        auto close = host.find(']');
        return host.substr(1, close == std::string::npos ? std::string::npos : close - 1);
    }
    // One colon: host:port. More: a bare IPv6 address.
    if (auto colon = host.rfind(':'); colon != std::string::npos && host.find(':') == colon)
        host = host.substr(0, colon);
    return host;
}

std::vector<std::string> resolveHost(const std::string& host) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE;
    addrinfo* res = nullptr;
    std::vector<std::string> out;
    if (getaddrinfo(host.empty() ? nullptr : host.c_str(), nullptr, &hints, &res) != 0) return out;
    for (addrinfo* a = res; a; a = a->ai_next) {
        char buf[INET6_ADDRSTRLEN] = {};
        const void* src =
            a->ai_family == AF_INET
                ? static_cast<const void*>(&reinterpret_cast<sockaddr_in*>(a->ai_addr)->sin_addr)
                : static_cast<const void*>(&reinterpret_cast<sockaddr_in6*>(a->ai_addr)->sin6_addr);
        if ((a->ai_family == AF_INET || a->ai_family == AF_INET6) &&
            inet_ntop(a->ai_family, src, buf, sizeof buf))
            out.push_back(buf);
    }
    freeaddrinfo(res);
    return out;
}

bool isLoopbackIp(const std::string& ip) {
    in_addr v4{};
    if (inet_pton(AF_INET, ip.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
    in6_addr v6{};
    if (inet_pton(AF_INET6, ip.c_str(), &v6) != 1) return false;
    if (IN6_IS_ADDR_LOOPBACK(&v6)) return true;
    return IN6_IS_ADDR_V4MAPPED(&v6) && v6.s6_addr[12] == 127;
}

bool isLoopbackAddress(const std::string& listen, const Resolver& resolve) {
    if (listen.rfind("unix:", 0) == 0 || listen.rfind("unix-abstract:", 0) == 0) return true;
    std::string host = hostOf(listen);
    if (host.rfind("ipv4:", 0) == 0 || host.rfind("ipv6:", 0) == 0) host = host.substr(5);
    if (host.empty()) return false;  // ":7411" binds every interface
    std::vector<std::string> addrs = resolve(host);
    if (addrs.empty()) return false;
    for (const std::string& a : addrs)
        if (!isLoopbackIp(a)) return false;
    return true;
}

namespace {

std::string readText(const char* path) {
    std::ifstream in(path);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// /proc/net/tcp lines: "sl local_address rem_address st ...", addresses as hex ADDR:PORT in
// host byte order per 32-bit word; state 0A is LISTEN.
void parseProcNet(const std::string& text, bool v6, int port, std::vector<std::string>* out) {
    std::istringstream in(text);
    std::string line;
    std::getline(in, line);  // the header
    while (std::getline(in, line)) {
        std::istringstream f(line);
        std::string sl, local, remote, state;
        if (!(f >> sl >> local >> remote >> state) || state != "0A") continue;
        auto colon = local.find(':');
        if (colon == std::string::npos) continue;
        if (std::strtol(local.c_str() + colon + 1, nullptr, 16) != port) continue;
        const std::string hex = local.substr(0, colon);
        unsigned char bytes[16] = {};
        const size_t words = v6 ? 4 : 1;
        if (hex.size() != words * 8) continue;
        for (size_t w = 0; w < words; ++w) {
            uint32_t v = uint32_t(std::strtoul(hex.substr(w * 8, 8).c_str(), nullptr, 16));
            std::memcpy(bytes + w * 4, &v, 4);  // the kernel printed the word in host order
        }
        char buf[INET6_ADDRSTRLEN] = {};
        if (inet_ntop(v6 ? AF_INET6 : AF_INET, bytes, buf, sizeof buf)) out->push_back(buf);
    }
}

}  // namespace

std::vector<std::string> listeningAddresses(int port, const std::string& tcp,
                                            const std::string& tcp6) {
    std::vector<std::string> out;
    parseProcNet(tcp, false, port, &out);
    parseProcNet(tcp6, true, port, &out);
    return out;
}

std::vector<std::string> listeningAddresses(int port) {
    return listeningAddresses(port, readText("/proc/net/tcp"), readText("/proc/net/tcp6"));
}

std::shared_ptr<grpc::ServerCredentials> serverCredentials(const ServerTls& tls) {
    if (!tls.enabled()) return grpc::InsecureServerCredentials();
    if (tls.certFile.empty() || tls.keyFile.empty())
        throwError("TLS needs both --tls-cert and --tls-key");
    grpc::SslServerCredentialsOptions o(
        tls.clientCaFile.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                 : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    o.pem_key_cert_pairs.push_back({farm::readPemFile(tls.keyFile, "TLS key"),
                                    farm::readPemFile(tls.certFile, "TLS certificate")});
    if (!tls.clientCaFile.empty())
        o.pem_root_certs = farm::readPemFile(tls.clientCaFile, "TLS client CA");
    return grpc::SslServerCredentials(o);
}

}  // namespace tessera::coord
