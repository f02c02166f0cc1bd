#include "auth.h"

#include <fmt/format.h>
#include <openssl/crypto.h>
#include <openssl/sha.h>

#include <fstream>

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
        throwError("{}: a token must have at least {} characters (this one has {}); make one with "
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
                             const std::vector<std::string>& workerTokens) {
    for (const auto& t : clientTokens) client_.push_back(hashOf(t));
    for (const auto& t : workerTokens) worker_.push_back(hashOf(t));
    enabled_ = !client_.empty() || !worker_.empty();
}

Status Authenticator::check(Role role, std::string_view authorization) const {
    if (!enabled_) return Status::OK;
    const auto& allowed = role == Role::Client ? client_ : worker_;
    if (allowed.empty())
        return Status(StatusCode::PERMISSION_DENIED,
                      fmt::format("this coordinator accepts no {} token: {} calls are disabled",
                                  roleName(role), roleName(role)));
    constexpr std::string_view kScheme = "Bearer ";
    if (authorization.empty())
        return Status(StatusCode::UNAUTHENTICATED,
                      fmt::format("a {} token is required (authorization: Bearer <token>)",
                                  roleName(role)));
    if (authorization.substr(0, kScheme.size()) != kScheme)
        return Status(StatusCode::UNAUTHENTICATED, "the authorization header is not 'Bearer <token>'");
    const auto h = hashOf(authorization.substr(kScheme.size()));
    // Look at every token, so the time taken says nothing about which one (if any) matched.
    int match = 0;
    for (const auto& a : allowed) match |= CRYPTO_memcmp(a.data(), h.data(), h.size()) == 0;
    if (match) return Status::OK;
    const auto& other = role == Role::Client ? worker_ : client_;
    for (const auto& a : other)
        if (CRYPTO_memcmp(a.data(), h.data(), h.size()) == 0)
            return Status(StatusCode::PERMISSION_DENIED,
                          fmt::format("a {} token cannot make {} calls",
                                      roleName(role == Role::Client ? Role::Worker : Role::Client),
                                      roleName(role)));
    return Status(StatusCode::UNAUTHENTICATED, fmt::format("the {} token is not valid", roleName(role)));
}

Status Authenticator::check(const grpc::ServerContext* ctx, Role role) const {
    if (!enabled_) return Status::OK;
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    std::string_view v;
    if (it != md.end()) v = std::string_view(it->second.data(), it->second.size());
    return check(role, v);
}

std::string Authenticator::clientId(const grpc::ServerContext* ctx) const {
    if (!enabled_) return "local";
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    if (it == md.end()) return "anonymous";
    auto h = hashOf(std::string_view(it->second.data(), it->second.size()));
    std::string id = "token-";
    for (int i = 0; i < 6; ++i) id += fmt::format("{:02x}", h[i]);
    return id;
}

bool isLoopbackAddress(const std::string& listen) {
    if (listen.rfind("unix:", 0) == 0) return true;
    std::string host = listen;
    if (!host.empty() && host[0] == '[') {
        auto close = host.find(']');
        host = host.substr(1, close == std::string::npos ? std::string::npos : close - 1);
    } else if (auto colon = host.rfind(':'); colon != std::string::npos &&
                                             host.find(':') == colon) {
        host = host.substr(0, colon);
    }
    if (host == "localhost" || host == "::1") return true;
    return host.rfind("127.", 0) == 0;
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
