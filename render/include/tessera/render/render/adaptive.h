// Rendering to a target error: after a few uniform passes, only the tiles whose estimated
// relMSE is still above their target get more passes, worst first, until every tile is below
// it or at the sample cap. It is a target-error job of the job model (renderJob,
// job_render.h): the farm's rule (tessera/job/refinement.h), with the same job::JobImage
// (docs/convergence.md).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>

#include "tessera/job/job_image.h"
#include "tessera/render/render/render.h"
#include "tessera/tiling.h"

namespace tessera {

class Scene;

struct AdaptiveRenderOptions {
    double targetError = 0;  // relMSE per tile to reach; 0: uniform (all tiles to maxSpp)
    uint64_t maxSpp = 0;     // cap per pixel; 0: the scene's sampleCount
    uint64_t passSpp = 0;    // samples per (tile, pass); 0: maxSpp / 32 (at least 1)
    uint32_t minPasses = 4;  // uniform passes before the estimate is trusted
    int tileSize = 32;
    uint64_t seed = 0;
    int threads = 0;  // 0: all cores
    RenderCore core = RenderCore::Wavefront;
    // Uniform (targetError 0): after each pass, with its index. Target-error: after every
    // tile count of merges and at the end. The estimator, seconds since the start. On a
    // render thread, with the merge lock held (renderJob).
    std::function<void(size_t round, const job::JobImage&, double seconds)> onPass;
    std::function<void(size_t done, size_t scheduledSoFar)> onProgress;
    // After each training iteration of an integrator that trains, for an image of maxSpp.
    std::function<void(size_t, uint64_t, double)> onTraining;
    // Set: no new tile pass is started; the tile passes in flight are merged (a uniform
    // render's unfinished pass is not) and onPass runs for what came since the last.
    const std::atomic<bool>* stop = nullptr;
};

struct AdaptiveRenderResult {
    job::JobImage image;  // the merged units and their estimated error
    double seconds = 0;
    uint64_t sppMax = 0;  // of the most refined tile
    uint64_t totalSamples = 0;
    uint64_t maxSpp = 0;
    uint64_t passSpp = 0;
    bool reachedTarget = false;  // every tile below the target (false when capped)
    bool interrupted = false;
    TrainingResult training;  // its seconds are part of `seconds`
};

AdaptiveRenderResult renderAdaptive(const Scene& scene, const AdaptiveRenderOptions& opts);

}  // namespace tessera
