#include "tessera/render/render/render.h"

#include "tessera/render/camera/camera.h"
#include "tessera/render/integrators/path_tracer.h"
#include "tessera/render/render/film_sample.h"
#include "tessera/render/render/job_render.h"
#include "tessera/render/render/splat.h"
#include "tessera/render/render/wavefront.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace {

// Where each camera sample lands: splatted over the pixels the filter reaches, or with
// importance into its own pixel with its FilterSampler weight.
struct Film {
    const ReconstructionFilter& filter;
    const FilterSampler* sampler;
    WeightedTile& out;

    Point2f position(uint32_t x, uint32_t y, Point2f u, float& weight, float& norm) const {
        if (!sampler) return Point2f(float(x), float(y)) + u;
        FilmSample s = sampleFilm(*sampler, x, y, u.x, u.y);
        weight = s.weight;
        norm = s.norm;
        return s.pos;
    }
    void add(uint32_t x, uint32_t y, Point2f pos, float weight, float norm,
             const Color3f& L) const {
        if (sampler)
            addSample(out, x, y, weight, norm, L);
        else
            splat(out, filter, filter.radius(), pos, L);
    }
};

void renderRowsScalar(const Scene& scene, const Rect& tile, int y0, int y1, SampleRange range,
                      uint64_t seed, Sampler& sampler, WeightedTile& out, uint64_t& invalid) {
    const Camera& cam = *scene.camera();
    const Film film{*cam.filter(), cam.filter()->sampler(), out};
    const Integrator& integ = *scene.integrator();
    for (int y = y0; y < y1; ++y)
        for (int x = tile.x0; x < tile.x1; ++x) {
            for (uint64_t s = range.begin; s < range.end; ++s) {
                sampler.startSample(seed, uint32_t(x), uint32_t(y), s);
                float weight = 1, norm = 1;
                Point2f pos =
                    film.position(uint32_t(x), uint32_t(y), sampler.next2D(), weight, norm);
                Ray3f ray;
                Color3f w = cam.sampleRay(ray, pos, sampler.next2D());
                Color3f L = w * integ.Li(scene, sampler, ray);
                // A NaN, infinite or negative sample would poison every pixel it touches and
                // every pass merged after it: count it, drop it.
                if (!L.isValid()) {
                    ++invalid;
                    continue;
                }
                film.add(uint32_t(x), uint32_t(y), pos, weight, norm, L);
            }
            out.count[out.index(x, y)] += uint32_t(range.count());
        }
}

void renderRows(const Scene& scene, const Rect& tile, int y0, int y1, SampleRange range,
                uint64_t seed, Sampler& sampler, WeightedTile& out, uint64_t& invalid,
                RenderCore core) {
    const PathTracer* paths = scene.integrator()->pathTracer();
    if (!paths || core == RenderCore::Scalar || paths->scalarOnly())
        return renderRowsScalar(scene, tile, y0, y1, range, seed, sampler, out, invalid);
    // One batch per thread for the life of the thread: its memory is fixed by its capacity.
    static thread_local PathBatch batch;
    renderRowsWavefront(scene, *paths, tile, y0, y1, range, seed, sampler, out, invalid, batch);
}

}  // namespace

void renderTile(const Scene& scene, const Rect& tile, SampleRange range, uint64_t seed,
                Sampler& sampler, WeightedTile& out, RenderCore core) {
    const Camera& cam = *scene.camera();
    out.allocate(tile, cam.filter()->borderSize(), cam.width(), cam.height());
    out.sampleBegin = range.begin;
    out.sampleEnd = range.end;
    out.replicate = sampler.replicate();
    uint64_t invalid = 0;
    renderRows(scene, tile, tile.y0, tile.y1, range, seed, sampler, out, invalid, core);
    out.invalidSamples = invalid;
}

LocalRenderResult renderLocal(const Scene& scene, const LocalRenderOptions& opts) {
    JobRenderOptions jo;
    jo.layout.tileSize = opts.tileSize;
    jo.layout.spp = opts.spp ? opts.spp : scene.sampler()->sampleCount();
    jo.layout.passSpp = opts.passSpp;
    jo.seed = opts.seed;
    jo.threads = opts.threads;
    jo.core = opts.core;
    jo.onTraining = opts.onTraining;
    jo.stop = opts.stop;
    if (opts.onPass)
        jo.onPass = [&](size_t pass, const job::JobImage& image, double seconds) {
            opts.onPass(pass, image.accumulator(), seconds);
        };
    jo.onProgress = opts.onProgress;
    JobRenderResult r = renderJob(scene, jo);
    LocalRenderResult res;
    res.accumulator = r.image.accumulator();
    res.seconds = r.seconds;
    res.spp = jo.layout.spp;
    res.interrupted = r.interrupted;
    res.training = r.training;
    return res;
}

}  // namespace tessera
