#include "tessera/render/render/adaptive.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>

#include "tessera/error.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace {

using Todo = std::vector<std::pair<size_t, double>>;  // (tile, priority)

// Per-tile targets. Tile t's error falls as c_t / n_t; the image error (the area-
// weighted mean over tiles) is lowest for a given sample budget when n_t ∝ √c_t, i.e.
// when tile errors are ∝ √c_t. So tile t's target is E·√c_t / mean(√c): the targets
// average E, and "every tile below its target" is the cheapest way to an image at E.
// (Equal targets, E for every tile, would cost as much as a uniform render.)
//
// err[i]: tile i's estimated error, infinite while it has fewer than minPasses passes;
// target[i]: the error it renders to.
void tileTargets(const AdaptiveRenderOptions& opts, const ErrorEstimator& estimator,
                 const std::vector<Rect>& tiles, const std::vector<uint64_t>& next,
                 const std::vector<uint32_t>& passes, uint32_t minPasses, std::vector<double>& err,
                 std::vector<double>& target) {
    err.assign(tiles.size(), INFINITY);
    target.assign(tiles.size(), opts.targetError);
    if (!(opts.targetError > 0)) return;
    double sumA = 0, sumARoot = 0;
    bool all = true;
    for (size_t i = 0; i < tiles.size(); ++i) {
        if (passes[i] < minPasses) {
            all = false;
            continue;
        }
        err[i] = estimator.tileRelMSE(tiles[i]);
        double a = double(tiles[i].area());
        sumA += a;
        sumARoot += a * std::sqrt(std::max(err[i], 0.0) * double(next[i]));
    }
    if (all && sumARoot > 0)
        for (size_t i = 0; i < tiles.size(); ++i)
            target[i] = opts.targetError * std::sqrt(err[i] * double(next[i])) * sumA / sumARoot;
}

// The tiles that get a pass this round, with their priority (unsorted).
Todo tilesToRender(const AdaptiveRenderOptions& opts, const AdaptiveRenderResult& res,
                   const std::vector<Rect>& tiles, const std::vector<uint64_t>& next,
                   const std::vector<uint32_t>& passes, uint32_t minPasses,
                   const std::vector<double>& err, const std::vector<double>& target) {
    Todo todo;
    for (size_t i = 0; i < tiles.size(); ++i) {
        if (next[i] >= res.maxSpp) continue;
        if (passes[i] < minPasses || opts.targetError == 0) {
            todo.push_back({i, INFINITY});
            continue;
        }
        if (err[i] > target[i]) {
            todo.push_back({i, err[i] / target[i]});
        } else if (!res.estimator.reliable(tiles[i])) {
            // Below its target by an estimate that rests on a few samples (the halves
            // disagree, or too few independent groups): the tile renders on until the
            // estimate can be trusted (docs/convergence.md, heavy tails).
            todo.push_back({i, 1.0});
        }
    }
    return todo;
}

}  // namespace

AdaptiveRenderResult renderAdaptive(const Scene& scene, const AdaptiveRenderOptions& opts) {
    using Clock = std::chrono::steady_clock;
    auto t0 = Clock::now();
    if (opts.targetError < 0 || std::isnan(opts.targetError))
        throwError("the target error must be positive, not {}", opts.targetError);
    std::unique_ptr<tbb::global_control> limit;
    if (opts.threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      size_t(opts.threads));
    const Camera& cam = *scene.camera();
    AdaptiveRenderResult res;
    res.maxSpp = opts.maxSpp ? opts.maxSpp : scene.sampler()->sampleCount();
    if (res.maxSpp == 0) throwError("the sample cap must be positive");
    res.passSpp = opts.passSpp ? opts.passSpp : std::max<uint64_t>(1, res.maxSpp / 32);
    const uint32_t minPasses = std::max<uint32_t>(2, opts.minPasses);
    auto tiles = makeTiles(cam.width(), cam.height(), opts.tileSize);
    std::vector<uint64_t> next(tiles.size(), 0);  // next sample index of every tile
    std::vector<uint32_t> passes(tiles.size(), 0);
    res.estimator.reset(cam.width(), cam.height());
    res.training = trainIntegrator(
        scene, res.maxSpp, {opts.tileSize, opts.seed, opts.core, opts.stop, opts.onTraining});
    if (res.training.interrupted) {
        res.interrupted = true;
        res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
        return res;
    }

    tbb::enumerable_thread_specific<std::unique_ptr<Sampler>> samplers(
        [&] { return scene.sampler()->clone(); });
    std::mutex mergeMutex;
    size_t done = 0, scheduled = 0;
    for (size_t round = 0;; ++round) {
        std::vector<double> err, target;
        tileTargets(opts, res.estimator, tiles, next, passes, minPasses, err, target);
        // The tiles that get a pass this round, worst first.
        Todo todo = tilesToRender(opts, res, tiles, next, passes, minPasses, err, target);
        if (todo.empty()) break;
        std::stable_sort(todo.begin(), todo.end(),
                         [](auto& a, auto& b) { return a.second > b.second; });
        scheduled += todo.size();
        std::vector<char> merged(todo.size(), 0);
        tbb::parallel_for(size_t(0), todo.size(), [&](size_t k) {
            if (opts.stop && opts.stop->load()) return;
            size_t i = todo[k].first;
            SampleRange r{next[i], std::min(res.maxSpp, next[i] + res.passSpp)};
            WeightedTile t;
            renderTile(scene, tiles[i], r, opts.seed, *samplers.local(), t, opts.core);
            std::lock_guard<std::mutex> g(mergeMutex);
            res.estimator.add(t);
            merged[k] = 1;
            ++done;
            if (opts.onProgress) opts.onProgress(done, scheduled);
        });
        for (size_t k = 0; k < todo.size(); ++k) {
            if (!merged[k]) continue;
            const size_t i = todo[k].first;
            next[i] = std::min(res.maxSpp, next[i] + res.passSpp);
            ++passes[i];
        }
        res.rounds = round + 1;
        if (opts.onPass)
            opts.onPass(round, res.estimator,
                        std::chrono::duration<double>(Clock::now() - t0).count());
        if (opts.stop && opts.stop->load()) {
            res.interrupted = true;
            break;
        }
    }
    // The image-level criterion the tile targets were chosen for.
    res.reachedTarget = opts.targetError > 0 && res.estimator.reliable() &&
                        res.estimator.estimatedRelMSE() <= opts.targetError;
    res.totalSamples = res.estimator.accumulator().totalSamples();
    res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return res;
}

}  // namespace tessera
