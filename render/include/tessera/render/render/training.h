// Training iterations of integrators that learn before they render the image (Trainable,
// integrators/integrator.h): each iteration renders the whole image, tile by tile in
// parallel, with samples of its own that the image never reuses, and discards the pixels.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "tessera/render/render/render_core.h"

namespace tessera {

class Scene;

struct TrainingOptions {
    int tileSize = 32;
    uint64_t seed = 0;  // the image's seed; training draws from a seed derived from it
    RenderCore core = RenderCore::Wavefront;
    const std::atomic<bool>* stop = nullptr;
    // After each iteration: its index, its samples per pixel and the seconds it took.
    std::function<void(size_t, uint64_t, double)> onIteration;
};

struct TrainingResult {
    size_t iterations = 0;  // run to the end
    uint64_t spp = 0;       // their samples per pixel together
    double seconds = 0;
    bool interrupted = false;
    // The integrator ended it after `iterations`, at the end of its schedule or before
    // (path_guided: its guide did not pay, and the image renders without one).
    bool ended = false;
    std::string why;     // why it ended (Trainable::whyEnded)
    size_t planned = 0;  // iterations in the schedule
};

// Runs the scene integrator's training for an image of `imageSpp` samples per pixel; nothing
// for integrators that do not train. The image rendered afterwards uses what was learnt.
TrainingResult trainIntegrator(const Scene& scene, uint64_t imageSpp, const TrainingOptions& opts);

// The seed training samples are drawn with, for an image's seed.
uint64_t trainingSeed(uint64_t imageSeed);

}  // namespace tessera
