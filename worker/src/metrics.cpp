#include "metrics.h"

#include <fmt/format.h>

#include <chrono>

#include "tessera/error.h"
#include "tessera/farm/metrics_server.h"

namespace tessera::workersvc {

std::string WorkerMetrics::prometheusText(const std::string& workerName) const {
    farm::PrometheusText w;
    w.family("tessera_worker_info", "gauge", "The worker's name and version.");
    w.sample("tessera_worker_info",
             "name=" + farm::PrometheusText::label(workerName) +
                 ",version=" + farm::PrometheusText::label(TESSERA_VERSION),
             "1");
    w.gauge("tessera_worker_registered", "1 while registered with a coordinator.", registered);
    w.gauge("tessera_worker_threads", "Render threads.", threads);
    w.gauge("tessera_worker_busy_threads",
            "Render threads rendering a unit now (each renders a unit of its own).", busyThreads);
    w.counter("tessera_worker_units_done_total",
              "Units rendered (their tile is sent to the coordinator).", unitsDone);
    w.counter("tessera_worker_result_calls_total",
              "CompleteWork calls that returned results (one or several units' each).",
              resultCalls);
    w.counter("tessera_worker_heartbeat_calls_total",
              "Heartbeat calls (a worker whose results carry its heartbeat makes few).",
              heartbeatCalls);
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
              double(renderMicros.load()) * 1e-6);
    w.seconds("tessera_worker_scene_load_seconds_total", "Wall seconds spent loading scenes.",
              double(sceneLoadMicros.load()) * 1e-6);
    w.counter("tessera_worker_scene_loads_total", "Scenes parsed and built.", sceneLoads);
    w.counter("tessera_worker_scene_reuses_total", "Units served by a scene that was still loaded.",
              sceneReuses);
    w.counter("tessera_worker_blob_cache_hits_total", "Scene files found in the blob cache.",
              blobHits);
    w.counter("tessera_worker_blob_cache_misses_total", "Scene files fetched from the coordinator.",
              blobMisses);
    w.counter("tessera_worker_blob_fetched_bytes_total",
              "Bytes of scene files fetched from the coordinator.", blobFetchedBytes);
    w.gauge("tessera_worker_blob_cache_bytes", "Bytes held in the blob cache.",
            int64_t(blobCacheBytes.load()));
    return w.text();
}

}  // namespace tessera::workersvc
