#include "http_server.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <httplib.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <thread>

#include "http_util.h"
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

using farm::jobJson;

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
                           hostHeader.substr(0, 100));
    if (!origin.empty()) {
        auto scheme = origin.find("://");
        if (scheme == std::string::npos || !ok(origin.substr(scheme + 3)))
            return fmt::format("requests from the page at '{}' are not accepted",
                               origin.substr(0, 100));
    }
    return {};
}

std::string prometheusText(const Coordinator::Metrics& m) {
    farm::PrometheusText w;
    w.family("tessera_jobs", "gauge", "Jobs by state.");
    for (auto s : {v1::JOB_STATE_QUEUED, v1::JOB_STATE_RUNNING, v1::JOB_STATE_DONE,
                   v1::JOB_STATE_FAILED, v1::JOB_STATE_CANCELLED}) {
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

struct HttpServer::Impl {
    Coordinator& coord;
    HttpOptions opts;
    std::unique_ptr<httplib::Server> server;
    httplib::Server& svr;
    std::thread thread;
    int port = 0;
    bool stopped = false;

    static std::unique_ptr<httplib::Server> make(const HttpOptions& o) {
        if (o.certFile.empty() && o.keyFile.empty()) return std::make_unique<httplib::Server>();
        if (o.certFile.empty() || o.keyFile.empty())
            throwError("HTTPS needs both a certificate and a key");
        auto s = std::make_unique<httplib::SSLServer>(
            o.certFile.c_str(), o.keyFile.c_str(),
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
        : coord(c), opts(std::move(o)), server(make(opts)), svr(*server) {}

    // Every /api/ request passes here before its handler.
    bool allowed(const httplib::Request& req, httplib::Response& res, HttpAccess access) {
        if (access == HttpAccess::Write) {
            // A page on another origin can POST a form but not a JSON body without a CORS
            // preflight, which this server never grants: this keeps cross-site requests out
            // even when no tokens are configured.
            const std::string ct = req.get_header_value("Content-Type");
            if (ct.rfind("application/json", 0) != 0) {
                sendJson(res, json{{"error", "POST bodies must be application/json"}}, 415);
                return false;
            }
        }
        if (!opts.check) return true;
        Status s = opts.check(req.get_header_value("Authorization"), access);
        if (s.ok()) return true;
        if (s.error_code() == StatusCode::UNAUTHENTICATED)
            res.set_header("WWW-Authenticate", "Bearer");
        sendError(res, s);
        return false;
    }

    void routes() {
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
            std::string next;
            json arr = json::array();
            for (const auto& j : coord.listJobs(limit, req.get_param_value("page_token"), &next))
                arr.push_back(jobJson(j));
            sendJson(res, json{{"jobs", arr}, {"next_page_token", next}});
        });

        const std::string job = R"(/api/jobs/([A-Za-z0-9._-]+))";
        svr.Get(job, [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            v1::JobInfo info;
            Status s = coord.getJob(req.matches[1], &info);
            if (!s.ok()) return sendError(res, s);
            sendJson(res, jobJson(info));
        });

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
                arr.push_back(json{{"seconds", p.seconds},
                                   {"spp", p.spp},
                                   {"error_estimate", number(p.errorEstimate)},
                                   {"rel_mse", number(p.relMse)}});
            sendJson(res, json{{"points", arr}});
        });

        svr.Post(job + "/cancel", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Write)) return;
            v1::JobState state;
            Status s = coord.cancel(req.matches[1], &state);
            if (!s.ok()) return sendError(res, s);
            sendJson(res,
                     json{{"id", std::string(req.matches[1])}, {"state", farm::stateName(state)}});
        });

        svr.Post(job + "/priority", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Write)) return;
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
            sendJson(res, jobJson(info));
        });

        svr.Get("/api/workers", [this](Req req, Res res) {
            if (!allowed(req, res, HttpAccess::Read)) return;
            const double now = farm::nowUnix();
            json arr = json::array();
            for (const auto& w : coord.listWorkers()) arr.push_back(farm::workerJson(w, now));
            sendJson(res, json{{"workers", arr}});
        });

        addOperationRoutes(svr, coord, [this](Req req, Res res, HttpAccess access) {
            return allowed(req, res, access);
        });

        // Unknown routes under /api/ answer JSON too, so the page can show the message.
        svr.set_error_handler([](Req req, Res res) {
            if (req.path.rfind("/api/", 0) != 0 || !res.body.empty()) return;
            std::string msg = res.status == 404
                                  ? fmt::format("no such route {} {}", req.method, req.path)
                                  : fmt::format(
                                        "HTTP {} for {} {} (a POST needs a body, "
                                        "e.g. {{}})",
                                        res.status, req.method, req.path);
            sendJson(res, json{{"error", msg}}, res.status);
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
    // An idle keep-alive connection holds a server thread, and stop() waits for it.
    impl_->svr.set_keep_alive_timeout(2);
    impl_->svr.set_socket_options([](socket_t sock) {
        int yes = 1;
        setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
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
    impl_->thread = std::thread([this] { impl_->svr.listen_after_bind(); });
    // httplib's stop() only takes effect once the accept loop runs: wait for it, so that a
    // stop right after start cannot leave the thread serving forever.
    while (!impl_->svr.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

HttpServer::~HttpServer() { stop(); }

std::unique_ptr<HttpServer> startHttpServer(Coordinator& coord, const std::string& listen,
                                            const Authenticator& auth, const ServerTls& tls) {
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
    o.check = [&auth](const std::string& authorization, HttpAccess) {
        // The dashboard reads and cancels like the `tessera` client: the client role both ways.
        return auth.check(Role::Client, authorization);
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
    impl_->svr.stop();
    if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace tessera::coord
