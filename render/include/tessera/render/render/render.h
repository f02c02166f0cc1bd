// The one entry point the worker and the local renderer share: "render samples [a, b) of
// tile T". Everything else (tiling, passes, merging) is bookkeeping around it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>

#include "tessera/accumulator.h"
#include "tessera/render/render/render_core.h"
#include "tessera/render/render/training.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

namespace tessera {

class Scene;
class Sampler;

// Renders samples [range.begin, range.end) of every pixel of `tile` into `out` (tile plus
// filter border, clipped to the image). `sampler` is a thread's own clone.
void renderTile(const Scene& scene, const Rect& tile, SampleRange range, uint64_t seed,
                Sampler& sampler, WeightedTile& out, RenderCore core = RenderCore::Wavefront);

struct LocalRenderOptions {
    uint64_t spp = 0;      // 0: the scene's sampleCount
    uint64_t passSpp = 0;  // samples per pass; 0: about 8 passes
    int tileSize = 32;
    uint64_t seed = 0;
    int threads = 0;  // 0: all cores
    RenderCore core = RenderCore::Wavefront;
    // Called after every completed pass (in order) with the pass index, the accumulator and
    // the seconds since the start; on a render thread, with the merge lock held.
    std::function<void(size_t pass, const Accumulator&, double seconds)> onPass;
    // Called as units complete, for a progress bar: (done, total).
    std::function<void(size_t, size_t)> onProgress;
    // After each training iteration of an integrator that trains (TrainingOptions).
    std::function<void(size_t, uint64_t, double)> onTraining;
    // Set (e.g. by a SIGINT handler): no new tile is started, and the render returns once
    // the tiles in flight are done, with `interrupted` set (and the unfinished pass left out).
    const std::atomic<bool>* stop = nullptr;
};

struct LocalRenderResult {
    // The passes merged; interrupted: those finished, each whole.
    Accumulator accumulator;
    double seconds = 0;
    uint64_t spp = 0;
    bool interrupted = false;
    TrainingResult training;  // its seconds are part of `seconds`
};

// Renders the whole image pass by pass, as a uniform job of the job model (renderJob,
// job_render.h): the same units, in the same order, as the farm.
LocalRenderResult renderLocal(const Scene& scene, const LocalRenderOptions& opts);

}  // namespace tessera
