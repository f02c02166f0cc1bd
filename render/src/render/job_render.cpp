#include "tessera/render/render/job_render.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <chrono>
#include <condition_variable>
#include <exception>
#include <limits>
#include <map>
#include <memory>
#include <mutex>

#include "tessera/render/camera/camera.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"

namespace tessera {

namespace {

using Clock = std::chrono::steady_clock;

// The in-process counterpart of the coordinator's Scheduler and Merger over one book: the
// render threads are its workers, and its lock is the coordinator's.
class LocalJob {
public:
    LocalJob(const Scene& scene, const JobRenderOptions& opts, JobRenderResult& res,
             Clock::time_point t0)
        : scene_(scene), opts_(opts), res_(res), book_(res.book), t0_(t0) {
        stagedPerPass_.assign(book_.passCount(), 0);
    }

    void run(int threads) {
        tbb::task_arena arena(threads);
        // One task per thread, each a render loop until the book has nothing left for it.
        arena.execute([&] {
            tbb::parallel_for(
                tbb::blocked_range<int>(0, threads, 1),
                [&](const tbb::blocked_range<int>&) { renderLoop(); }, tbb::simple_partitioner());
        });
        std::lock_guard<std::mutex> lk(mu_);
        if (error_) std::rethrow_exception(error_);
        // The units merged since the last record (an interrupted target-error render).
        if (book_.adaptive() && book_.done() > recordedAt_) record();
        res_.interrupted = stopping() && !book_.drained();
    }

private:
    bool stopping() const { return opts_.stop && opts_.stop->load(); }
    double elapsed() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

    // Whether a thread may take the book's next unit: one is pending and, of a uniform job,
    // it is at most one pass ahead of the passes merged.
    bool takeable() const {
        if (!book_.hasPending()) return false;
        return book_.adaptive() || book_.id(book_.front()).pass <= book_.passesDone() + 1;
    }

    // One render thread: units until the book has none left for it, the render is stopped
    // or a thread failed. The first failure ends every thread and is rethrown by run():
    // the units it left taken would otherwise keep the others waiting.
    void renderLoop() {
        std::unique_lock<std::mutex> lk(mu_);
        try {
            std::unique_ptr<Sampler> sampler = scene_.sampler()->clone();
            for (;;) {
                // A stop request comes from a signal handler, which cannot notify: look again
                // every so often.
                while (!ended() && !takeable() && !book_.drained())
                    cv_.wait_for(lk, std::chrono::milliseconds(50));
                if (ended() || !takeable()) return;
                const uint32_t u = book_.take();
                const Rect tile = book_.tileOf(u);
                const SampleRange range = book_.passOf(u);
                lk.unlock();
                WeightedTile t;
                renderTile(scene_, tile, range, opts_.seed, *sampler, t, opts_.core);
                lk.lock();
                if (book_.adaptive())
                    mergeRefining(u, t);
                else
                    mergeInOrder(u, std::move(t));
                cv_.notify_all();
            }
        } catch (...) {
            if (!lk.owns_lock()) lk.lock();
            if (!error_) error_ = std::current_exception();
            cv_.notify_all();
        }
    }
    bool ended() const { return stopping() || error_ != nullptr; }

    // A uniform job: staged until its pass is the next one whole, then merged with it in tile
    // order.
    void mergeInOrder(uint32_t u, WeightedTile&& t) {
        ++stagedPerPass_[book_.id(u).pass];
        staged_.emplace(u, std::move(t));
        progress(book_.done() + staged_.size());
        for (uint32_t p = book_.passesDone();
             p < book_.passCount() && stagedPerPass_[p] == book_.tileCount();
             p = book_.passesDone()) {
            for (uint32_t tile = 0; tile < book_.tileCount(); ++tile) {
                const uint32_t v = book_.index({tile, p});
                auto it = staged_.find(v);
                book_.beginMerge(v);
                res_.image.add(it->second);
                staged_.erase(it);
                book_.finishMerge(v);
            }
            if (opts_.onPass) opts_.onPass(p, res_.image, elapsed());
        }
    }

    // A target-error job: merged now; the tile's estimate and the plan follow, as in the
    // coordinator's Merger and Scheduler::refine.
    void mergeRefining(uint32_t u, const WeightedTile& t) {
        book_.beginMerge(u);
        res_.image.add(t);
        book_.finishMerge(u);
        const uint32_t tile = book_.id(u).tile;
        const Rect& r = book_.tiles()[tile];
        const ErrorEstimator::RegionEstimate e = res_.image.regionEstimate(r);
        book_.setTileError(tile, e.relMSE,
                           e.reliability() == ErrorEstimator::Reliability::Reliable);
        if (job::Refinement plan = book_.refine(opts_.targetError); plan.ready)
            res_.plan = std::move(plan);
        progress(book_.done());
        if (book_.done() - recordedAt_ >= book_.tileCount() || book_.drained()) record();
    }

    void record() {
        recordedAt_ = book_.done();
        if (opts_.onPass) opts_.onPass(records_++, res_.image, elapsed());
    }

    void progress(size_t rendered) const {
        if (!opts_.onProgress) return;
        opts_.onProgress(rendered, book_.done() + book_.pendingCount() + book_.leased());
    }

    const Scene& scene_;
    const JobRenderOptions& opts_;
    JobRenderResult& res_;
    job::UnitBook& book_;
    const Clock::time_point t0_;
    std::mutex mu_;
    std::condition_variable cv_;
    std::exception_ptr error_;  // the first render thread's failure
    // A uniform job's units rendered ahead of their pass: still taken in the book.
    std::map<uint32_t, WeightedTile> staged_;
    std::vector<uint32_t> stagedPerPass_;
    // A target-error job's records: how many so far, and the units merged at the last one.
    size_t records_ = 0;
    uint32_t recordedAt_ = 0;
};

}  // namespace

JobRenderResult renderJob(const Scene& scene, const JobRenderOptions& opts) {
    const auto t0 = Clock::now();
    std::unique_ptr<tbb::global_control> limit;
    if (opts.threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      size_t(opts.threads));
    const Camera& cam = *scene.camera();
    job::UnitLayout layout = opts.layout;
    layout.width = cam.width();
    layout.height = cam.height();
    JobRenderResult res;
    res.book = job::UnitBook(layout, std::numeric_limits<uint64_t>::max());
    res.image.reset(cam.width(), cam.height());
    res.training =
        trainIntegrator(scene, layout.spp,
                        {int(layout.tileSize), opts.seed, opts.core, opts.stop, opts.onTraining});
    if (res.training.interrupted) {
        res.interrupted = true;
        res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
        return res;
    }
    res.book.scheduleInitial();
    const int threads = opts.threads > 0 ? opts.threads : tbb::this_task_arena::max_concurrency();
    LocalJob(scene, opts, res, t0).run(std::max(1, threads));
    res.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return res;
}

}  // namespace tessera
