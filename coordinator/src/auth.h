// Who may call what. Clients (submit, watch, cancel, fetch) and workers (register, lease,
// complete, fetch blobs) each present a bearer token of their own role; a worker token
// cannot submit or cancel, a client token cannot lease work. A job belongs to the client
// token that submitted it: any client may read it, only that token or an admin token (which
// may make every client call, on any job) may change it. Tokens are compared by their
// SHA-256 in constant time. With no token configured at all, authentication is off — which
// the coordinator only allows when it listens on loopback — and every caller is "local".
#pragma once

#include <grpcpp/grpcpp.h>

#include <array>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace tessera::coord {

enum class Role { Client, Worker };
const char* roleName(Role r);

class Authenticator {
public:
    Authenticator() = default;  // off
    Authenticator(const std::vector<std::string>& clientTokens,
                  const std::vector<std::string>& workerTokens,
                  const std::vector<std::string>& adminTokens = {});

    static const Authenticator& off();  // accepts every call (loopback farms, tests)

    bool enabled() const { return enabled_; }
    // `authorization` is the raw header value ("Bearer <token>"), empty when absent.
    grpc::Status check(Role role, std::string_view authorization) const;
    grpc::Status check(const grpc::ServerContext* ctx, Role role) const;
    // Who is calling, for job owners and per-client limits: the fingerprint of the token
    // presented (never the token itself), or "local" without authentication.
    std::string clientId(const grpc::ServerContext* ctx) const;
    struct Caller {
        std::string id;      // as clientId
        bool admin = false;  // an admin token, or authentication off
    };
    // Of a call that passed check(Role::Client, ...).
    Caller caller(std::string_view authorization) const;
    Caller caller(const grpc::ServerContext* ctx) const;
    // OK when `who` may change job `jobId`, which `owner` submitted; else PERMISSION_DENIED
    // saying whose job it is.
    static grpc::Status mayChange(const Caller& who, const std::string& owner,
                                  const std::string& jobId);

private:
    using Hash = std::array<unsigned char, 32>;
    bool enabled_ = false;
    std::vector<Hash> client_, worker_, admin_;
};

// Every token in a file: one per line, blank lines and '#' comments ignored. Throws
// tessera::Error naming the file (and line) for an unreadable file or a weak token.
std::vector<std::string> readTokens(const std::string& path);
// Throws unless the token is long enough to resist guessing.
void checkTokenStrength(const std::string& token, const std::string& where);

// The numeric addresses a host name stands for (getaddrinfo); empty when it does not resolve.
using Resolver = std::function<std::vector<std::string>(const std::string& host)>;
std::vector<std::string> resolveHost(const std::string& host);
// The host part of "host:port", "[v6]:port" or "host" (brackets removed).
std::string hostOf(const std::string& listen);
// True for a numeric address in 127.0.0.0/8 or ::1 (or ::ffff:127.x.y.z).
bool isLoopbackIp(const std::string& ip);
// True for addresses only this machine can reach: unix sockets, and host names or numeric
// addresses every one of whose resolved addresses is a loopback address. The text alone does
// not decide: "127.farm.test" may resolve anywhere. A name that does not resolve is not
// loopback (the server would fail to bind it anyway).
bool isLoopbackAddress(const std::string& listen, const Resolver& resolve = resolveHost);
// The local addresses of the listening TCP sockets on `port` (from /proc/net/tcp and tcp6,
// whose text can be passed for tests): what the server actually bound.
std::vector<std::string> listeningAddresses(int port);
std::vector<std::string> listeningAddresses(int port, const std::string& tcp,
                                            const std::string& tcp6);

// TLS for the coordinator's port: certificate chain and key (PEM), and when `clientCaFile` is
// set, mutual TLS that requires and verifies a client certificate signed by that CA.
struct ServerTls {
    std::string certFile, keyFile, clientCaFile;
    bool enabled() const { return !certFile.empty() || !keyFile.empty(); }
};
std::shared_ptr<grpc::ServerCredentials> serverCredentials(const ServerTls& tls);

}  // namespace tessera::coord
