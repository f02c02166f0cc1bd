// Samples per second of whole local renders (renderLocal: tiles, passes, merging included) of
// Tessera's Cornell box at 2 threads:
//   direct_mis on scenes/cbox/cbox-diffuse.xml (diffuse spheres), and
//   path_mis on scenes/cbox/cbox.xml (mirror and glass spheres), when this build has it.
// Each iteration renders the full 256 x 256 image at 16 spp. The figure to quote is the
// `samples_per_second` counter (camera samples / wall-clock second); check the load average
// the benchmark prints, since other work on the machine lowers it.
//
//   build/bin/tessera_bench_render [--benchmark_filter=direct_mis] [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>

#include <chrono>
#include <ctime>
#include <string>

#include "tessera/error.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace {

void renderBench(benchmark::State& state, const char* scene, const char* integrator, int threads) {
    std::shared_ptr<tessera::Scene> s;
    try {
        tessera::ParseOptions po;
        po.integratorOverride = integrator;
        s = tessera::loadScene(std::string(TESSERA_SCENES_DIR) + "/" + scene, po);
    } catch (const std::exception& e) {
        state.SkipWithError(e.what());
        return;
    }
    tessera::LocalRenderOptions o;
    o.threads = threads;
    o.spp = 16;
    uint64_t samples = 0;
    double seconds = 0, cpuSeconds = 0;
    for (auto _ : state) {
        auto t0 = std::chrono::steady_clock::now();
        std::clock_t c0 = std::clock();
        tessera::LocalRenderResult r = tessera::renderLocal(*s, o);
        cpuSeconds += double(std::clock() - c0) / CLOCKS_PER_SEC;
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        samples += r.accumulator.totalSamples();
        benchmark::DoNotOptimize(r.accumulator.sums().data());
    }
    state.counters["samples_per_second"] = double(samples) / seconds;
    // Per second of CPU time of the whole process (all render threads): on a machine shared
    // with other work this is the steadier figure; on an idle machine it is about
    // samples_per_second / threads.
    state.counters["samples_per_cpu_second"] = double(samples) / cpuSeconds;
    state.counters["threads"] = threads;
    state.SetItemsProcessed(int64_t(samples));
}

BENCHMARK_CAPTURE(renderBench, direct_mis_cbox_diffuse_2threads, "cbox/cbox-diffuse.xml",
                  "direct_mis", 2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK_CAPTURE(renderBench, path_mis_cbox_2threads, "cbox/cbox.xml", "path_mis", 2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
