// The worker's Prometheus metrics: counters the render loop bumps, and an optional HTTP
// endpoint serving them as Prometheus text (`--metrics-listen`). The loop never waits on a
// scrape: every value is an atomic read by the HTTP thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

namespace tessera::workersvc {

struct WorkerMetrics {
    // Units whose tile was rendered and sent, units that failed (scene or render error, sent
    // back as an error), units abandoned because the coordinator was unreachable.
    std::atomic<uint64_t> unitsDone{0}, unitsFailed{0}, unitsAbandoned{0};
    // CompleteWork calls: results of fast units share calls, so fewer than the units.
    std::atomic<uint64_t> resultCalls{0};
    // Heartbeat calls: a worker whose results carry its heartbeat makes few.
    std::atomic<uint64_t> heartbeatCalls{0};
    // Per-pixel samples: tile area times the unit's sample count.
    std::atomic<uint64_t> samples{0};
    // Samples the integrator returned as NaN/Inf/negative and the film dropped.
    std::atomic<uint64_t> invalidSamples{0};
    // Microseconds, so that the counters stay integral and lock-free; exposed in seconds.
    std::atomic<uint64_t> renderMicros{0}, sceneLoadMicros{0};
    std::atomic<int> busyThreads{0};
    std::atomic<int> threads{0};
    // The content-addressed blob cache (scene files and meshes).
    std::atomic<uint64_t> blobHits{0}, blobMisses{0}, blobFetchedBytes{0}, blobCacheBytes{0};
    // Loaded scenes: a unit of a job whose scene is still loaded reuses it.
    std::atomic<uint64_t> sceneLoads{0}, sceneReuses{0};
    std::atomic<int> registered{0};

    // The whole exposition in Prometheus text format 0.0.4.
    std::string prometheusText(const std::string& workerName) const;
};

}  // namespace tessera::workersvc
