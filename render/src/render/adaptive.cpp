#include "tessera/render/render/adaptive.h"

#include <algorithm>
#include <cmath>

#include "tessera/error.h"
#include "tessera/render/render/job_render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

AdaptiveRenderResult renderAdaptive(const Scene& scene, const AdaptiveRenderOptions& opts) {
    if (opts.targetError < 0 || std::isnan(opts.targetError))
        throwError("the target error must be positive, not {}", opts.targetError);
    AdaptiveRenderResult res;
    res.maxSpp = opts.maxSpp ? opts.maxSpp : scene.sampler()->sampleCount();
    if (res.maxSpp == 0) throwError("the sample cap must be positive");
    res.passSpp = opts.passSpp ? opts.passSpp : std::max<uint64_t>(1, res.maxSpp / 32);
    JobRenderOptions jo;
    jo.layout.tileSize = opts.tileSize;
    jo.layout.spp = res.maxSpp;
    jo.layout.passSpp = res.passSpp;
    jo.layout.adaptive = opts.targetError > 0;
    jo.layout.minPasses = std::max<uint32_t>(2, opts.minPasses);
    jo.targetError = opts.targetError;
    jo.seed = opts.seed;
    jo.threads = opts.threads;
    jo.core = opts.core;
    jo.onPass = opts.onPass;
    jo.onProgress = opts.onProgress;
    jo.onTraining = opts.onTraining;
    jo.stop = opts.stop;
    JobRenderResult r = renderJob(scene, jo);
    res.image = std::move(r.image);
    res.seconds = r.seconds;
    res.interrupted = r.interrupted;
    res.training = r.training;
    res.sppMax = r.book.sppMax();
    // The image-level criterion the tile targets were chosen for.
    res.reachedTarget = opts.targetError > 0 && res.image.reliable() &&
                        res.image.estimatedRelMSE() <= opts.targetError;
    res.totalSamples = res.image.accumulator().totalSamples();
    return res;
}

}  // namespace tessera
