// tessera-worker: renders units for a coordinator. Opens no port of its own, except the
// optional Prometheus endpoint (--metrics-listen).
#include <absl/synchronization/mutex.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <memory>
#include <thread>

#include "tessera/build_info.h"
#include "tessera/embree_isas.h"
#include "tessera/farm/common.h"
#include "tessera/farm/metrics_server.h"
#include "tessera/farm/security_cli.h"
#include "tessera/render/geometry/accel.h"
#include "worker.h"

namespace {
// The command line: the worker's options and the flags that become them.
struct WorkerArgs {
    tessera::workersvc::WorkerOptions o;
    std::string cache = "tessera-cache", logLevel = "info", metricsListen, embreeIsa;
    uint64_t cacheMb = 4096;
    int pollMs = 5000, delayMs = 0;
    tessera::farm::SecurityFlags security;
};

void addWorkerOptions(CLI::App& app, WorkerArgs& a) {
    tessera::workersvc::WorkerOptions& o = a.o;
    app.add_option("--coordinator", o.coordinator,
                   "Coordinator address (default: "
                   "$TESSERA_COORDINATOR, else the local default port)")
        ->envname("TESSERA_COORDINATOR");
    app.add_option("--threads", o.threads, "Render threads (default: all cores)")
        ->check(CLI::Range(0, 4096))
        ->envname("TESSERA_THREADS");
    app.add_option("--cache", a.cache, "Content-addressed blob cache folder")
        ->envname("TESSERA_CACHE");
    app.add_option("--cache-limit-mb", a.cacheMb, "Cache size above which old blobs are evicted")
        ->envname("TESSERA_CACHE_LIMIT_MB");
    app.add_option("--name", o.name, "Name shown by `tessera workers` (default: host-pid)")
        ->envname("TESSERA_WORKER_NAME");
    app.add_option("--poll-ms", a.pollMs, "Long-poll wait for work")->check(CLI::Range(10, 30000));
    app.add_option("--debug-unit-delay-ms", a.delayMs,
                   "Sleep before each unit (for tests that need a worker caught mid-lease)")
        ->check(CLI::Range(0, 3600000));
    app.add_flag("--compact-bvh", o.compactBvh,
                 "Build compact BVHs: about half their memory, slower tracing")
        ->envname("TESSERA_COMPACT_BVH");
    app.add_option("--embree-isa", a.embreeIsa,
                   "Force Embree's code path (sse2, sse4.2, avx, avx2, avx512; default: the "
                   "widest this CPU has). For reproducing another machine's hits, not for speed")
        ->check(CLI::IsMember({"sse2", "sse4.2", "avx", "avx2", "avx512"}))
        ->envname("TESSERA_EMBREE_ISA");
    app.add_option("--tags", o.tags,
                   "Pools this worker serves, comma-separated (letters, digits, -_.:): it gets "
                   "units only of jobs whose --require tags it has every one of")
        ->delimiter(',')
        ->envname("TESSERA_WORKER_TAGS");
    app.set_version_flag("--version", [] {
        return tessera::versionReport("tessera-worker", tessera::embreeIsaSummary());
    });
    app.add_option("--max-scenes", o.maxScenes, "Scenes kept loaded, one per job")
        ->check(CLI::Range(1, 64));
    app.add_option("--metrics-listen", a.metricsListen,
                   "Serve Prometheus metrics at http://ADDR/metrics (HOST:PORT, e.g. "
                   "0.0.0.0:9464; port 0 picks a free one; default: off)")
        ->envname("TESSERA_METRICS_LISTEN");
    app.add_option("--log-level", a.logLevel, "trace, debug, info, warn, error")
        ->envname("TESSERA_LOG_LEVEL");
    tessera::farm::addSecurityOptions(&app, a.security, "TESSERA_WORKER_TOKEN");
}

// The parsed flags into the worker's options (name, cache, waits), and the log set up.
void finishOptions(WorkerArgs& a) {
    tessera::workersvc::WorkerOptions& o = a.o;
    if (o.name.empty()) {
        char host[256] = {0};
        gethostname(host, sizeof(host) - 1);
        o.name = std::string(host) + "-" + std::to_string(getpid());
    }
    o.embreeIsa = a.embreeIsa;
    o.cacheDir = a.cache;
    o.cacheLimitBytes = a.cacheMb << 20;
    o.pollWait = std::chrono::milliseconds(a.pollMs);
    o.unitDelay = std::chrono::milliseconds(a.delayMs);
    spdlog::set_level(spdlog::level::from_str(a.logLevel));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e worker " + o.name + " %l %v");
}

// SIGTERM and SIGINT blocked in every thread, to be taken by sigwait in one.
sigset_t blockStopSignals() {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    return set;
}

int runWorker(WorkerArgs& a, const sigset_t& set) {
    tessera::workersvc::WorkerOptions& o = a.o;
    std::unique_ptr<tbb::global_control> limit;
    if (o.threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      size_t(o.threads));
    try {
        tessera::setEmbreeIsa(a.embreeIsa);
        // Fails here, before registering, on a CPU that lacks the forced code path.
        tessera::embreeDevice();
        o.security = a.security.resolve();
        tessera::workersvc::Worker w(o);
        std::unique_ptr<tessera::farm::MetricsServer> metrics;
        if (!a.metricsListen.empty()) {
            metrics = std::make_unique<tessera::farm::MetricsServer>(
                a.metricsListen, [&w, name = o.name] { return w.metrics().prometheusText(name); },
                "tessera-worker");
            spdlog::info("event=metrics-listening addr={}", metrics->address());
        }
        std::thread sig([&] {
            int s = 0;
            sigwait(&set, &s);
            spdlog::info("event=stopping signal={}", s);
            w.stop();
        });
        sig.detach();
        return w.run();
    } catch (const std::exception& e) {
        spdlog::error("event=fatal error=\"{}\"", e.what());
        return 1;
    }
}
}  // namespace

int main(int argc, char** argv) {
    // Debian's Abseil is built without NDEBUG, so every absl::Mutex inside gRPC records lock
    // order for deadlock reports: a few percent of a busy process's CPU. Tessera's own locks
    // are std::mutex, which it never covered.
    absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
    CLI::App app{"Tessera worker: pulls units from a coordinator and renders them"};
    WorkerArgs a;
    a.o.coordinator = tessera::farm::defaultCoordinatorAddress();
    addWorkerOptions(app, a);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    finishOptions(a);
    const sigset_t set = blockStopSignals();
    return runWorker(a, set);
}
