// The coordinator's HTTP side: the web dashboard (static files built into the
// binary), its JSON API under /api/, and Prometheus metrics on /metrics. See
// docs/dashboard.md for the routes.
#pragma once

#include <grpcpp/support/status.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "auth.h"
#include "coordinator.h"

namespace tessera::coord {

// What a request wants to do, for the access check.
enum class HttpAccess {
    Read,       // GET under /api/
    Write,      // POST under /api/ (worker modes, blocklists)
    ChangeJob,  // POST under /api/jobs/ID/ (cancel, priority, retry, delete): a Write that
                // the job check (HttpOptions::jobCheck) sees too
};

// The one place every /api/ request is judged: given the request's Authorization header
// (empty when absent), OK lets it through; UNAUTHENTICATED or PERMISSION_DENIED turn it
// away with 401 / 403 and the status message. Unset: every request is allowed (the gRPC
// side has no tokens either then).
using HttpAccessCheck =
    std::function<grpc::Status(const std::string& authorization, HttpAccess access)>;

// Bounds on what HTTP clients may hold, so that slow or many connections of some cannot
// starve the others: every connection has a thread of its own, and a request must arrive
// in time.
struct HttpLimits {
    // Connections one peer address may hold at once; one more is answered 503 at once.
    uint32_t maxConnectionsPerClient = 32;
    // Connections all peers may hold at once; one more is answered 503 at once.
    uint32_t maxConnections = 256;
    // A request's line, headers and body must have arrived this long after the connection
    // was accepted (its first request) or after the request's first byte (later ones on a
    // kept-alive connection); else it is answered 408 and the connection closed.
    double requestSeconds = 5;
};

struct HttpOptions {
    std::string listen;  // host:port; port 0 takes any free port
    // PEM certificate chain and key: serve HTTPS (the coordinator passes its --tls-cert);
    // with a client CA, only clients with a certificate it signed get through (mutual TLS).
    std::string certFile, keyFile, clientCaFile;
    HttpAccessCheck check;
    // For HttpAccess::ChangeJob, after `check`: whether the caller may change that job (its
    // owner or an admin). Unset: any caller `check` lets through.
    std::function<grpc::Status(const std::string& authorization, const std::string& jobId)>
        jobCheck;
    HttpLimits limits;
    // Host names a request's Host header (and a POST's Origin) may name, compared without
    // case; the port, when given, must be the bound one. Empty: any. Without tokens the
    // coordinator sets the loopback names: a page of another site whose name an attacker
    // points at 127.0.0.1 (DNS rebinding) then gets no answer.
    std::vector<std::string> allowedHosts;
};

// Empty when `hostHeader` ("name", "name:port", "[v6]:port") names an allowed host on `port`,
// else why not. `origin` ("scheme://host[:port]"), when not empty, must name one too.
std::string checkHostHeader(const std::string& hostHeader, const std::string& origin,
                            const std::vector<std::string>& allowed, int port);

class HttpServer {
public:
    // Binds at once (throws tessera::Error when it cannot) and serves from its own threads.
    HttpServer(Coordinator& coord, HttpOptions opts);
    ~HttpServer();
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    int port() const;
    void stop();  // idempotent; in-flight requests finish

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The coordinator's --http-listen: beyond loopback only with tokens (the gRPC port's rule),
// /api/ calls need a client token when tokens are on, HTTPS with the gRPC port's
// certificate when it has one. `auth` must outlive the server.
std::unique_ptr<HttpServer> startHttpServer(Coordinator& coord, const std::string& listen,
                                            const Authenticator& auth, const ServerTls& tls,
                                            const HttpLimits& limits = {});

// The Prometheus text exposition (format 0.0.4) of a metrics snapshot.
std::string prometheusText(const Coordinator::Metrics& m);

}  // namespace tessera::coord
