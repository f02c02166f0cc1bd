#include "metrics.h"

#include <fmt/format.h>
#include <httplib.h>

#include <chrono>

#include "tessera/error.h"

namespace tessera::workersvc {

namespace {

std::string escapeLabel(const std::string& v) {
    std::string out;
    for (char c : v) {
        if (c == '\\' || c == '"') out += '\\';
        if (c == '\n') {
            out += "\\n";
            continue;
        }
        out += c;
    }
    return out;
}

struct Writer {
    std::string out;
    void metric(const char* name, const char* type, const char* help, const std::string& value) {
        out += fmt::format("# HELP {} {}\n# TYPE {} {}\n{} {}\n", name, help, name, type, name,
                           value);
    }
    void counter(const char* name, const char* help, uint64_t v) {
        metric(name, "counter", help, std::to_string(v));
    }
    void gauge(const char* name, const char* help, int64_t v) {
        metric(name, "gauge", help, std::to_string(v));
    }
    void seconds(const char* name, const char* help, uint64_t micros) {
        metric(name, "counter", help, fmt::format("{:.6f}", double(micros) * 1e-6));
    }
};

}  // namespace

std::string WorkerMetrics::prometheusText(const std::string& workerName) const {
    Writer w;
    w.out = fmt::format(
        "# HELP tessera_worker_info The worker's name and version.\n"
        "# TYPE tessera_worker_info gauge\n"
        "tessera_worker_info{{name=\"{}\",version=\"{}\"}} 1\n",
        escapeLabel(workerName), escapeLabel(TESSERA_VERSION));
    w.gauge("tessera_worker_registered", "1 while registered with a coordinator.", registered);
    w.gauge("tessera_worker_threads", "Render threads.", threads);
    w.gauge("tessera_worker_busy_threads",
            "Render threads while a unit renders (all of them: a unit is one parallel tile), "
            "else 0.",
            busyThreads);
    w.counter("tessera_worker_units_done_total", "Units rendered (their tile is sent to the coordinator).",
              unitsDone);
    w.counter("tessera_worker_units_failed_total",
              "Units that failed (scene or render error) and were reported as failed.",
              unitsFailed);
    w.counter("tessera_worker_units_abandoned_total",
              "Units given up because the coordinator was unreachable (their lease expires).",
              unitsAbandoned);
    w.counter("tessera_worker_samples_total",
              "Pixel samples rendered (tile pixels times samples per pixel).", samples);
    w.counter("tessera_worker_invalid_samples_total",
              "Samples dropped by the film as NaN, infinite or negative.", invalidSamples);
    w.seconds("tessera_worker_render_seconds_total", "Wall seconds spent rendering tiles.",
              renderMicros);
    w.seconds("tessera_worker_scene_load_seconds_total", "Wall seconds spent loading scenes.",
              sceneLoadMicros);
    w.counter("tessera_worker_scene_loads_total", "Scenes parsed and built.", sceneLoads);
    w.counter("tessera_worker_scene_reuses_total",
              "Units served by a scene that was still loaded.", sceneReuses);
    w.counter("tessera_worker_blob_cache_hits_total", "Scene files found in the blob cache.",
              blobHits);
    w.counter("tessera_worker_blob_cache_misses_total",
              "Scene files fetched from the coordinator.", blobMisses);
    w.counter("tessera_worker_blob_fetched_bytes_total",
              "Bytes of scene files fetched from the coordinator.", blobFetchedBytes);
    w.gauge("tessera_worker_blob_cache_bytes", "Bytes held in the blob cache.",
            int64_t(blobCacheBytes.load()));
    return w.out;
}

MetricsServer::MetricsServer(const std::string& listen, const WorkerMetrics& metrics,
                             std::string workerName)
    : server_(std::make_unique<httplib::Server>()) {
    size_t colon = listen.rfind(':');
    if (colon == std::string::npos)
        throwError("--metrics-listen '{}': expected HOST:PORT (for example 0.0.0.0:9464)", listen);
    std::string host = listen.substr(0, colon), portText = listen.substr(colon + 1);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
        host = host.substr(1, host.size() - 2);
    if (host.empty()) host = "0.0.0.0";
    int port = -1;
    try {
        size_t used = 0;
        port = std::stoi(portText, &used);
        if (used != portText.size()) port = -1;
    } catch (const std::exception&) {
    }
    if (port < 0 || port > 65535)
        throwError("--metrics-listen '{}': '{}' is not a port number", listen, portText);

    // Scrapes are rare and tiny: two HTTP threads, not one per core.
    server_->new_task_queue = [] { return new httplib::ThreadPool(2); };
    server_->Get("/metrics", [&metrics, name = std::move(workerName)](const httplib::Request&,
                                                                       httplib::Response& res) {
        res.set_content(metrics.prometheusText(name), "text/plain; version=0.0.4; charset=utf-8");
    });
    server_->Get("/", [](const httplib::Request&, httplib::Response& res) {
        res.set_content("tessera-worker: metrics at /metrics\n", "text/plain");
    });
    if (port == 0) {
        port = server_->bind_to_any_port(host);
        if (port < 0) throwError("--metrics-listen '{}': cannot bind", listen);
    } else if (!server_->bind_to_port(host, port)) {
        throwError("--metrics-listen '{}': cannot bind (address in use or not local?)", listen);
    }
    address_ = (host.find(':') != std::string::npos ? "[" + host + "]" : host) + ":" +
               std::to_string(port);
    thread_ = std::thread([this] {
        server_->listen_after_bind();
        finished_ = true;
    });
}

MetricsServer::~MetricsServer() {
    // stop() is a no-op until the listen loop runs: wait for it, or for its early end.
    while (!server_->is_running() && !finished_)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    server_->stop();
    if (thread_.joinable()) thread_.join();
}

}  // namespace tessera::workersvc
