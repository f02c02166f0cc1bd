// tessera-coordinator: hands out units, merges tiles, serves clients. See docs/farm.md.
#include <absl/synchronization/mutex.h>
#include <signal.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "auth.h"
#include "coordinator.h"
#include "http_server.h"
#include "services.h"
#include "sqlite_store.h"
#include "state_lock.h"
#include "tessera/build_info.h"
#include "tessera/error.h"
#include "tessera/farm/metrics_server.h"

namespace {

// Tokens from the files, else from $TESSERA_{CLIENT,WORKER,ADMIN}_TOKEN. Without any, only a
// loopback coordinator may run: anyone who can reach its port could otherwise submit work or
// pose as a worker and feed it wrong tiles.
tessera::coord::Authenticator makeAuthenticator(const std::string& clientFile,
                                                const std::string& workerFile,
                                                const std::string& adminFile,
                                                const std::string& listen) {
    auto tokens = [](const std::string& file, const char* env) {
        if (!file.empty()) return tessera::coord::readTokens(file);
        std::vector<std::string> v;
        if (const char* t = std::getenv(env); t && *t) {
            tessera::coord::checkTokenStrength(t, std::string("$") + env);
            v.push_back(t);
        }
        return v;
    };
    auto client = tokens(clientFile, "TESSERA_CLIENT_TOKEN");
    auto worker = tokens(workerFile, "TESSERA_WORKER_TOKEN");
    auto admin = tokens(adminFile, "TESSERA_ADMIN_TOKEN");
    tessera::coord::Authenticator auth(client, worker, admin);
    if (!auth.enabled() && !tessera::coord::isLoopbackAddress(listen))
        tessera::throwError(
            "--listen {} is reachable from other machines: configure tokens "
            "(--client-token-file and --worker-token-file, or "
            "$TESSERA_CLIENT_TOKEN and $TESSERA_WORKER_TOKEN), or listen on "
            "127.0.0.1",
            listen);
    if (auth.enabled() && ((client.empty() && admin.empty()) || worker.empty()))
        spdlog::warn("event=auth-partial only {} tokens are configured: {} calls will be refused",
                     client.empty() ? "worker" : "client", client.empty() ? "client" : "worker");
    return auth;
}

// The command line's values; the defaults are CoordinatorOptions' own, so that the library
// and the program agree.
struct Flags {
    const tessera::coord::CoordinatorOptions defaults;
    std::string listen = "127.0.0.1:" + std::to_string(tessera::farm::kDefaultPort);
    std::string state = "tessera-state", portFile, logLevel = "info";
    std::string httpListen, httpPortFile, metricsListen;
    int ttlMs = int(defaults.leaseTtl.count()), attempts = defaults.maxAttempts,
        blocklist = defaults.blocklistAfter;
    int checkpointSeconds =
        int(std::chrono::duration_cast<std::chrono::seconds>(defaults.checkpointEvery).count());
    double unitSeconds = defaults.unitSeconds;
    uint32_t retainJobs = defaults.retention.maxJobs;
    double retainSeconds = defaults.retention.maxSeconds;
    uint64_t maxEndedBytes = defaults.retention.maxBytes;
    double extendSeconds = defaults.retention.extendSeconds;
    tessera::coord::Limits lim;
    uint64_t maxMessageBytes = defaults.maxMessageBytes;
    std::string clientTokenFile, workerTokenFile, adminTokenFile;
    tessera::coord::ServerTls tls;
    tessera::coord::HttpLimits httpLimits;
};

// The state folder, scheduling and retention.
void addStateOptions(CLI::App& app, Flags& f) {
    app.add_option("--listen", f.listen, "Address to listen on (port 0: any free port)")
        ->envname("TESSERA_LISTEN");
    app.add_option("--state", f.state,
                   "State folder: tessera.db (jobs, workers, blob index), blobs/, jobs/ "
                   "(checkpoints and journals of running jobs), results/")
        ->envname("TESSERA_STATE");
    app.add_option("--checkpoint-seconds", f.checkpointSeconds,
                   "How often a running job's buffer is checkpointed (every merge is journaled "
                   "in between)")
        ->check(CLI::Range(1, 86400))
        ->envname("TESSERA_CHECKPOINT_SECONDS");
    app.add_option("--unit-seconds", f.unitSeconds,
                   "Jobs submitted without --pass-spp get passes sized so that one unit lasts "
                   "about this long on a worker (measured on earlier units of the scene; 0: "
                   "about 8 passes)")
        ->check(CLI::Range(0.0, 3600.0))
        ->envname("TESSERA_UNIT_SECONDS");
    app.add_option("--retain-jobs", f.retainJobs,
                   "Ended (done, failed, cancelled) jobs kept, those that ended last; older ones "
                   "are removed with their results, logs and the blobs no other job uses "
                   "(0: no limit)")
        ->envname("TESSERA_RETAIN_JOBS");
    app.add_option("--retain-seconds", f.retainSeconds,
                   "How long an ended job is kept after it ended (default: 7 days; 0: no limit)")
        ->check(CLI::Range(0.0, 1e10))
        ->envname("TESSERA_RETAIN_SECONDS");
    app.add_option("--extend-seconds", f.extendSeconds,
                   "How long a done job keeps its final merge state (about its merge buffers' "
                   "size) for `tessera extend`, and only while --max-ended-bytes allows "
                   "(default: 1 day; 0: none is kept, done jobs cannot be extended)")
        ->check(CLI::Range(0.0, 1e10))
        ->envname("TESSERA_EXTEND_SECONDS");
    app.add_option("--max-ended-bytes", f.maxEndedBytes,
                   "Bytes all ended jobs may keep together (records, specs, results, logs; "
                   "suffixes: KiB, MiB, GiB): beyond it the jobs that ended earliest are removed "
                   "as by --retain-jobs, the latest is always kept (0: no limit)")
        ->transform(CLI::AsSizeValue(false))
        ->envname("TESSERA_MAX_ENDED_BYTES");
    app.add_option("--lease-ttl-ms", f.ttlMs, "Lease time-to-live without a heartbeat")
        ->check(CLI::Range(50, 3600000))
        ->envname("TESSERA_LEASE_TTL_MS");
    app.add_option("--max-attempts", f.attempts, "Failures of one unit before its job fails")
        ->check(CLI::Range(1, 100))
        ->envname("TESSERA_MAX_ATTEMPTS");
    app.add_option("--blocklist-after", f.blocklist,
                   "Failed units of a job after which a worker gets no more of it")
        ->check(CLI::Range(1, 1000))
        ->envname("TESSERA_BLOCKLIST_AFTER");
}

// Port files, the dashboard and metrics addresses, logging.
void addServingOptions(CLI::App& app, Flags& f) {
    app.add_option("--port-file", f.portFile, "Write the bound port to this file once listening");
    app.add_option("--http-listen", f.httpListen,
                   "Serve the web dashboard, its JSON API and /metrics on this address "
                   "(host:port, port 0: any free port; off when empty)")
        ->envname("TESSERA_HTTP_LISTEN");
    app.add_option("--http-port-file", f.httpPortFile,
                   "Write the bound HTTP port to this file once listening");
    app.add_option("--metrics-listen", f.metricsListen,
                   "Serve only Prometheus /metrics on this address (host:port), e.g. for a "
                   "scraper that must not reach the dashboard; it shows no job ids or names")
        ->envname("TESSERA_METRICS_LISTEN");
    app.add_option("--log-level", f.logLevel, "trace, debug, info, warn, error")
        ->envname("TESSERA_LOG_LEVEL");
}

// What a job and a call may ask for.
void addLimitOptions(CLI::App& app, Flags& f) {
    // CLI::PositiveNumber's message prints its range up to the largest double, in full.
    const CLI::Validator positive(
        [](std::string& s) -> std::string {
            try {
                size_t used = 0;
                if (std::stod(s, &used) > 0 && used == s.size()) return {};
            } catch (const std::exception&) {
            }
            return "must be a number greater than 0, not '" + s + "'";
        },
        "POSITIVE");
    app.add_option("--max-resolution", f.lim.maxResolution, "Largest image side a job may ask for")
        ->check(CLI::Range(1, 65536))
        ->envname("TESSERA_MAX_RESOLUTION");
    app.add_option("--max-spp", f.lim.maxSpp, "Most samples per pixel a job may ask for")
        ->check(positive)
        ->envname("TESSERA_MAX_SPP");
    app.add_option("--max-files-per-job", f.lim.maxFilesPerJob,
                   "Most files (scene, meshes) per job")
        ->check(positive)
        ->envname("TESSERA_MAX_FILES_PER_JOB");
    app.add_option("--max-blob-bytes", f.lim.maxBlobBytes, "Largest file a client may upload")
        ->check(positive)
        ->envname("TESSERA_MAX_BLOB_BYTES");
    app.add_option("--max-job-bytes", f.lim.maxJobBytes, "Most bytes of files one job may use")
        ->check(positive)
        ->envname("TESSERA_MAX_JOB_BYTES");
    app.add_option("--max-spec-bytes", f.lim.maxSpecBytes,
                   "Largest job description (SubmitJob's spec: the manifest, names, camera) a "
                   "client may submit, in bytes (suffixes: KiB, MiB)")
        ->transform(CLI::AsSizeValue(false))
        ->check(CLI::Range(uint64_t(4) << 10, uint64_t(1) << 30))
        ->envname("TESSERA_MAX_SPEC_BYTES");
    app.add_option("--max-jobs-per-client", f.lim.maxActiveJobsPerClient,
                   "Most queued or running jobs per client token")
        ->check(positive)
        ->envname("TESSERA_MAX_JOBS_PER_CLIENT");
    app.add_option("--max-memory", f.lim.maxMemory,
                   "Merge buffers all queued and running jobs may hold together, in bytes "
                   "(suffixes: KiB, MiB, GiB); a job beyond it is refused (default: half of "
                   "this machine's memory)")
        ->transform(CLI::AsSizeValue(false))
        ->envname("TESSERA_MAX_MEMORY");
    app.add_option("--max-job-memory", f.lim.maxJobMemory,
                   "Merge buffers one job may hold, in bytes (about 190 per pixel; default: "
                   "--max-memory)")
        ->transform(CLI::AsSizeValue(false))
        ->envname("TESSERA_MAX_JOB_MEMORY");
    app.add_option("--max-message-bytes", f.maxMessageBytes, "Largest gRPC request accepted")
        ->check(CLI::Range(uint64_t(4) << 20, uint64_t(1) << 30))
        ->envname("TESSERA_MAX_MESSAGE_BYTES");
}

// Tokens, the dashboard's connections and TLS.
void addAccessOptions(CLI::App& app, Flags& f) {
    app.add_option("--client-token-file", f.clientTokenFile,
                   "Tokens clients must present, one per line (or $TESSERA_CLIENT_TOKEN)")
        ->envname("TESSERA_CLIENT_TOKEN_FILE");
    app.add_option("--worker-token-file", f.workerTokenFile,
                   "Tokens workers must present, one per line (or $TESSERA_WORKER_TOKEN)")
        ->envname("TESSERA_WORKER_TOKEN_FILE");
    app.add_option("--admin-token-file", f.adminTokenFile,
                   "Admin tokens, one per line (or $TESSERA_ADMIN_TOKEN): every client call, on "
                   "any job; a client token changes only the jobs it submitted")
        ->envname("TESSERA_ADMIN_TOKEN_FILE");
    app.add_option("--http-max-connections-per-client", f.httpLimits.maxConnectionsPerClient,
                   "Dashboard connections one address may hold at once (one more is answered "
                   "503)")
        ->check(CLI::Range(1, 10000))
        ->envname("TESSERA_HTTP_MAX_CONNECTIONS_PER_CLIENT");
    app.add_option("--http-max-connections", f.httpLimits.maxConnections,
                   "Dashboard connections all addresses may hold at once, a thread each")
        ->check(CLI::Range(1, 10000))
        ->envname("TESSERA_HTTP_MAX_CONNECTIONS");
    app.add_option("--http-request-seconds", f.httpLimits.requestSeconds,
                   "A dashboard request (line, headers and body) must arrive within this long "
                   "of its connection or, on a kept-alive one, of its first byte (else 408)")
        ->check(CLI::Range(0.1, 3600.0))
        ->envname("TESSERA_HTTP_REQUEST_SECONDS");
    app.add_option("--tls-cert", f.tls.certFile, "PEM certificate chain: serve TLS")
        ->envname("TESSERA_TLS_CERT");
    app.add_option("--tls-key", f.tls.keyFile, "PEM private key of --tls-cert")
        ->envname("TESSERA_TLS_KEY");
    app.add_option("--tls-client-ca", f.tls.clientCaFile,
                   "PEM CA: require client certificates it signed (mutual TLS)")
        ->envname("TESSERA_TLS_CLIENT_CA");
}

tessera::coord::CoordinatorOptions coordinatorOptions(const Flags& f) {
    tessera::coord::CoordinatorOptions o;
    o.stateDir = f.state;
    o.leaseTtl = std::chrono::milliseconds(f.ttlMs);
    o.maxAttempts = f.attempts;
    o.blocklistAfter = f.blocklist;
    o.checkpointEvery = std::chrono::seconds(f.checkpointSeconds);
    o.unitSeconds = f.unitSeconds;
    o.retention.maxJobs = f.retainJobs;
    o.retention.maxSeconds = f.retainSeconds;
    o.retention.maxBytes = f.maxEndedBytes;
    o.retention.extendSeconds = f.extendSeconds;
    o.limits = f.lim;
    o.maxMessageBytes = f.maxMessageBytes;
    return o;
}

// Written whole under another name and renamed: a reader never sees half a number.
void writePortFile(const std::string& file, int port) {
    std::string tmp = file + ".tmp";
    std::ofstream(tmp) << port << "\n";
    std::rename(tmp.c_str(), file.c_str());
}

// Serves until SIGTERM or SIGINT arrives in `signals`, then shuts down in order.
void serve(const Flags& f, const sigset_t& signals) {
    const tessera::coord::CoordinatorOptions o = coordinatorOptions(f);
    const tessera::coord::Authenticator auth =
        makeAuthenticator(f.clientTokenFile, f.workerTokenFile, f.adminTokenFile, f.listen);
    std::filesystem::create_directories(f.state);
    tessera::coord::StateLock lock(f.state);
    tessera::coord::Coordinator coord(o, std::make_unique<tessera::coord::SqliteStateStore>(
                                             std::filesystem::path(f.state) / "tessera.db"));
    auto server = tessera::coord::startServer(coord, f.listen, auth, f.tls);
    if (!auth.enabled() && server->port > 0) {
        // The name was resolved before binding; what was bound is what counts.
        for (const std::string& a : tessera::coord::listeningAddresses(server->port))
            if (!tessera::coord::isLoopbackIp(a))
                tessera::throwError(
                    "--listen {} bound {} port {}, which other machines can "
                    "reach: configure tokens or listen on 127.0.0.1",
                    f.listen, a, server->port);
    }
    lock.describe(fmt::format("listening on {}, port {}", f.listen, server->port));
    spdlog::info("event=listening address={} port={} state={} lease_ttl_ms={} auth={} tls={}",
                 f.listen, server->port, f.state, f.ttlMs, auth.enabled() ? "tokens" : "off",
                 f.tls.enabled() ? (f.tls.clientCaFile.empty() ? "on" : "mutual") : "off");
    std::unique_ptr<tessera::coord::HttpServer> http;
    if (!f.httpListen.empty()) {
        http = tessera::coord::startHttpServer(coord, f.httpListen, auth, f.tls, f.httpLimits);
        if (!f.httpPortFile.empty()) writePortFile(f.httpPortFile, http->port());
    }
    std::unique_ptr<tessera::farm::MetricsServer> metricsServer;
    if (!f.metricsListen.empty()) {
        metricsServer = std::make_unique<tessera::farm::MetricsServer>(
            f.metricsListen, [&coord] { return tessera::coord::prometheusText(coord.metrics()); },
            "tessera-coordinator");
        spdlog::info("event=metrics-listening addr={}", metricsServer->address());
    }
    if (!f.portFile.empty()) writePortFile(f.portFile, server->port);
    int sig = 0;
    sigwait(&signals, &sig);
    spdlog::info("event=stopping signal={}", sig);
    if (http) http->stop();
    metricsServer.reset();
    // Stop taking calls first, then write every running job's checkpoint: the next start
    // then resumes without replaying journals.
    coord.shutdown();
    server->server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    server->server->Wait();
    coord.flush();
    spdlog::info("event=stopped");
}

}  // namespace

int main(int argc, char** argv) {
    // Debian's Abseil is built without NDEBUG, so every absl::Mutex inside gRPC records lock
    // order for deadlock reports: a few percent of a busy process's CPU. Tessera's own locks
    // are std::mutex, which it never covered.
    absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
    CLI::App app{"Tessera coordinator: schedules units, merges tiles, serves clients and workers"};
    // --help shows every default (lease TTL, unit seconds, limits) beside its flag.
    app.option_defaults()->always_capture_default();
    app.set_version_flag("--version",
                         tessera::versionReport("tessera-coordinator",
                                                "not linked (the coordinator traces no rays)"));
    Flags f;
    addStateOptions(app, f);
    addServingOptions(app, f);
    addLimitOptions(app, f);
    addAccessOptions(app, f);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    spdlog::set_level(spdlog::level::from_str(f.logLevel));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e coordinator %l %v");

    // Signals are taken by a dedicated thread so that shutdown runs outside a handler.
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    pthread_sigmask(SIG_BLOCK, &set, nullptr);

    try {
        serve(f, set);
    } catch (const std::exception& e) {
        spdlog::error("event=fatal error={}", e.what());
        return 1;
    }
    return 0;
}
