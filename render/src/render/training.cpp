#include "tessera/render/render/training.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <chrono>

#include "tessera/render/camera/camera.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

uint64_t trainingSeed(uint64_t imageSeed) {
    // SplitMix64 of the seed and a constant: a different stream of numbers for every seed.
    uint64_t z = imageSeed ^ 0x747261696e696e67ull;  // "training"
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

TrainingResult trainIntegrator(const Scene& scene, uint64_t imageSpp, const TrainingOptions& opts) {
    TrainingResult res;
    Trainable* t = scene.integrator()->trainable();
    if (!t) return res;
    using Clock = std::chrono::steady_clock;
    const auto start = Clock::now();
    const Camera& cam = *scene.camera();
    const auto tiles = makeTiles(cam.width(), cam.height(), opts.tileSize);
    const uint64_t seed = trainingSeed(opts.seed);
    tbb::enumerable_thread_specific<std::unique_ptr<Sampler>> samplers(
        [&] { return scene.sampler()->clone(); });
    t->startTraining();
    const std::vector<uint64_t> schedule = t->trainingSchedule(imageSpp);
    res.planned = schedule.size();
    uint64_t first = 0;
    for (size_t k = 0; k < schedule.size(); ++k) {
        const auto t0 = Clock::now();
        const SampleRange range{first, first + schedule[k]};
        t->beginIteration(k);
        tbb::parallel_for(size_t(0), tiles.size(), [&](size_t i) {
            if (opts.stop && opts.stop->load()) return;
            WeightedTile discard;
            renderTile(scene, tiles[i], range, seed, *samplers.local(), discard, opts.core);
        });
        if (opts.stop && opts.stop->load()) {
            // What the cut iteration recorded depends on which tiles ran: forget it.
            res.interrupted = true;
            t->endIteration(k, schedule.size(), 0);
            break;
        }
        const bool goOn = t->endIteration(k, schedule.size(), schedule[k]);
        first = range.end;
        res.iterations = k + 1;
        res.spp = first;
        if (opts.onIteration)
            opts.onIteration(k, schedule[k],
                             std::chrono::duration<double>(Clock::now() - t0).count());
        if (!goOn) {
            res.ended = true;
            res.why = t->whyEnded();
            break;
        }
    }
    res.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return res;
}

}  // namespace tessera
