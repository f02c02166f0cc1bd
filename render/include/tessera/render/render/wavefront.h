// The wavefront (stream) renderer of the path tracers (integrators/path_tracer.h): each render
// thread advances a batch of paths stage by stage (camera rays, closest hits in packets, hit
// records, emission, light samples, shadow rays in packets, BSDF sampling grouped by BSDF,
// roulette, refill), instead of one path at a time. It computes the same estimator as
// PathTracer::Li with the same sample dimensions.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>

#include "tessera/render/core/vector.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

namespace tessera {

class Scene;
class PathTracer;

// One thread's path batch; reused across tiles so that rendering allocates nothing per tile.
// Its memory is fixed by the capacity: the same for every scene and image size.
class PathBatch {
public:
    static constexpr uint32_t kDefaultCapacity = 256;
    explicit PathBatch(uint32_t capacity = kDefaultCapacity);
    ~PathBatch();
    PathBatch(const PathBatch&) = delete;
    PathBatch& operator=(const PathBatch&) = delete;

    uint32_t capacity() const;
    size_t memoryBytes() const;

    struct Impl;

private:
    std::unique_ptr<Impl> impl_;
    friend void renderRowsWavefront(const Scene&, const PathTracer&, const Rect&, int, int,
                                    SampleRange, uint64_t, const Sampler&, WeightedTile&, uint64_t&,
                                    PathBatch&);
    friend void tracePaths(const Scene&, const PathTracer&, const Sampler&, PathBatch&, uint64_t,
                           Point2f, const std::function<void(uint64_t, SampleId&, Point2f&)>&,
                           const std::function<void(uint64_t, const Color3f&)>&);
};

// Renders samples `range` of the pixels of rows [y0, y1) of `tile` into `out` (allocated by
// the caller for the tile and its filter border; pixel counts are added here) and adds the
// number of dropped invalid samples to `invalid`.
void renderRowsWavefront(const Scene& scene, const PathTracer& integrator, const Rect& tile, int y0,
                         int y1, SampleRange range, uint64_t seed, const Sampler& sampler,
                         WeightedTile& out, uint64_t& invalid, PathBatch& batch);

// Traces `count` camera samples of the caller's choosing (Nori's <test> files use it):
// make(k, id, origin) names sample k and its film origin, its film position is
// origin + extent * (the sample's film dimensions), and done(k, L) receives its radiance
// (camera weight included), in any order.
void tracePaths(const Scene& scene, const PathTracer& integrator, const Sampler& sampler,
                PathBatch& batch, uint64_t count, Point2f extent,
                const std::function<void(uint64_t, SampleId&, Point2f&)>& make,
                const std::function<void(uint64_t, const Color3f&)>& done);

}  // namespace tessera
