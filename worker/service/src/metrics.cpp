#include "metrics.h"

#include <fmt/format.h>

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

}  // namespace tessera::workersvc
