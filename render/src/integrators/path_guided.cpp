/* Plugin `path_guided` (integrator): path_mis with path guiding (Müller, Gross and Novák,
 * "Practical Path Guiding", EGSR 2017). Before the image, training iterations of 1, 2, 4, ...
 * samples per pixel learn an SD-tree (guiding/sd_tree.h) of where light arrives from; the
 * image's samples then choose directions at smooth surfaces from a mixture of the BSDF and
 * that guide, weighted by the mixture's density. Next event estimation stays, weighted by the
 * power heuristic against the mixture. Training samples shape the guide only: the image is
 * made of its own samples, all with the final guide, so its error estimate holds as for the
 * other integrators; training time counts in the render's time.
 *
 * On a farm the coordinator learns (guiding/guide_wire.h): a unit binds the iteration's guide
 * and statistics of its own to its thread (Trainable::bindThread), and Li uses those instead
 * of the trainer's.
 *
 * The last six parameters are read through guiding/guide_config.h, which a farm's
 * coordinator reads too.
 *
 * Parameters:
 *   integer maxDepth              longest path in segments, camera segment included
 *                                 (default -1: unlimited)
 *   integer rrDepth               bounces before Russian roulette may end a path (default 4)
 *   float bsdfFraction            share of directions sampled from the BSDF where the guide
 *                                 has learnt something, above 0; the rest follow the guide
 *                                 (default 0.5; with learnFraction, until a leaf learns its own)
 *   boolean learnFraction         each spatial leaf learns its fraction: of 0.1, 0.3, ... 0.9
 *                                 and 1, the one whose estimated second moment of the vertex's
 *                                 estimate was lowest in the last iteration (default true)
 *   integer trainingSpp           samples per pixel of the first training iteration; each
 *                                 next one doubles (default 1)
 *   float trainingBudget          training samples at most, as a share of the image's
 *                                 (default 0.125; 0: no training, no guide)
 *   float spatialThreshold        a spatial leaf splits when its records in an iteration pass
 *                                 this times the square root of a quarter of the iteration's
 *                                 samples per pixel (default 12000)
 *   float directionalThreshold    share of a leaf's energy above which a directional cell
 *                                 splits (default 0.01)
 *   integer guideKiB              bound on the guide's size (default 16384)
 *   float minGain                 the guide is kept only while it pays: from the third
 *                                 iteration on, one whose statistics say the learnt fractions
 *                                 would cut the guided vertices' second moment by less than
 *                                 this share ends the training, and the image renders without
 *                                 a guide, as path_mis (default 0.3; 0: always kept)
 */
#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>

#include "tessera/render/guiding/guide_config.h"
#include "tessera/render/guiding/guide_wire.h"
#include "tessera/render/guiding/mixture.h"
#include "tessera/render/guiding/sd_tree.h"
#include "tessera/render/integrators/path_dimensions.h"
#include "tessera/render/integrators/path_tracer.h"
#include "tessera/render/integrators/path_vertex.h"

namespace tessera {

namespace {

// A farm iteration's frozen guide.
class GuideState final : public TrainedState {
public:
    explicit GuideState(Guide g) : guide(std::move(g)) {}
    const Guide guide;
};

// A unit's statistics, laid out from the guide of `state`.
class GuideUnitStats final : public UnitStatistics {
public:
    GuideUnitStats(const GuideState& s, const GuideParams& p)
        : state(&s), stats(GuideStats::next(s.guide, p)) {}
    std::string bytes(uint32_t iteration, uint64_t samples) const override {
        return saveStats(*stats, iteration, samples);
    }
    const GuideState* state;
    std::unique_ptr<GuideStats> stats;
};

class GuideTrainer;

// What a thread renders with while a farm unit is bound to it (Trainable::bindThread); the
// trainer it was bound through, so that another path_guided on the same thread is not
// affected.
struct GuideBinding {
    const GuideTrainer* owner = nullptr;
    const Guide* guide = nullptr;
    GuideStats* stats = nullptr;
};
thread_local GuideBinding tGuideBinding;

// The guide the image samples from, and the statistics of the iteration being trained.
class GuideTrainer final : public Trainable {
public:
    GuideConfig config;
    std::unique_ptr<Guide> guide;
    std::unique_ptr<GuideStats> stats;  // set while an iteration trains
    double lastRatio_ = -1;             // the last iteration's GuideStats::momentRatio
    // Each render thread's records of the iteration (added to `stats` when it ends), while
    // the copies take at most kThreadStatsBytes together; threads beyond record into `stats`.
    struct ThreadStats {
        std::unique_ptr<GuideStats> stats;
        bool shared = false;
    };
    static constexpr size_t kThreadStatsBytes = size_t(256) << 20;
    mutable tbb::enumerable_thread_specific<ThreadStats> threadStats_;
    mutable std::atomic<size_t> threadStatsBytes_{0};

    void startTraining() override {
        guide = std::make_unique<Guide>(Guide::first());
        stats.reset();
    }

    std::vector<uint64_t> trainingSchedule(uint64_t imageSpp) const override {
        return tessera::trainingSchedule(config, imageSpp);
    }
    void beginIteration(size_t) override {
        stats = GuideStats::next(*guide, config.params);
        threadStats_.clear();
        threadStatsBytes_ = 0;
    }
    bool endIteration(size_t k, size_t planned, uint64_t spp) override {
        bool goOn = true;
        // The threads' records, whole: integer sums, the same in any order.
        if (spp > 0)
            for (const ThreadStats& t : threadStats_)
                if (t.stats) stats->add(*t.stats);
        threadStats_.clear();
        threadStatsBytes_ = 0;
        if (spp > 0) {
            lastRatio_ = stats->momentRatio();
            goOn = keepsGuide(config, k, planned, lastRatio_);
            guide = std::make_unique<Guide>(goOn ? learn(*stats, double(spp), config.params)
                                                 : Guide::first());
        }
        stats.reset();
        return goOn;
    }
    std::string whyEnded() const override {
        return fmt::format(
            "the guide would cut the guided vertices' second moment by {:.1f}%, below minGain "
            "{:.0f}%: the image renders without it",
            100 * (1 - lastRatio_), 100 * config.minGain);
    }

    std::shared_ptr<const TrainedState> initialState() const override {
        return std::make_shared<GuideState>(Guide::first());
    }
    std::shared_ptr<const TrainedState> loadState(std::string_view bytes) const override {
        return std::make_shared<GuideState>(loadGuide(bytes));
    }
    std::unique_ptr<UnitStatistics> statisticsFor(const TrainedState& s) const override {
        return std::make_unique<GuideUnitStats>(stateOf(s), config.params);
    }
    void bindThread(const TrainedState* s, UnitStatistics* us) const override {
        if (!s) {
            if (tGuideBinding.owner == this) tGuideBinding = {};
            return;
        }
        const GuideState& state = stateOf(*s);
        GuideStats* stats = nullptr;
        if (us) {
            auto* g = dynamic_cast<GuideUnitStats*>(us);
            if (!g) throw Error("path_guided: statistics of another integrator");
            if (g->state != &state)
                throw Error("path_guided: statistics laid out for another state");
            stats = g->stats.get();
        }
        tGuideBinding = {this, &state.guide, stats};
    }

    // The guide and the statistics renders on this thread use (the guide is null before
    // training starts).
    const Guide* guideHere() const {
        return tGuideBinding.owner == this ? tGuideBinding.guide : guide.get();
    }
    // Whether renders on this thread record (as statsHere() would say, without making the
    // thread's copy).
    bool recordsHere() const {
        return tGuideBinding.owner == this ? tGuideBinding.stats != nullptr : stats != nullptr;
    }
    GuideStats* statsHere() const {
        if (tGuideBinding.owner == this) return tGuideBinding.stats;
        if (!stats) return nullptr;
        ThreadStats& mine = threadStats_.local();
        if (!mine.stats && !mine.shared) {
            // A copy of its own while the copies stay within the bound, else the shared ones.
            const size_t b = stats->sameLayoutBytes();
            if (threadStatsBytes_.fetch_add(b) + b <= kThreadStatsBytes)
                mine.stats = GuideStats::sameLayout(*stats);
            else
                mine.shared = true;
        }
        return mine.shared ? stats.get() : mine.stats.get();
    }

private:
    static const GuideState& stateOf(const TrainedState& s) {
        auto* g = dynamic_cast<const GuideState*>(&s);
        if (!g) throw Error("path_guided: a trained state of another integrator");
        return *g;
    }
};

// c / beta per channel (0 where the throughput is 0): what arrives at a vertex whose
// outgoing throughput is beta, from radiance that reached the camera as c.
Color3f divide(const Color3f& c, const Color3f& beta) {
    return {beta.r > 0 ? c.r / beta.r : 0.0f, beta.g > 0 ? c.g / beta.g : 0.0f,
            beta.b > 0 ? c.b / beta.b : 0.0f};
}

// The guided vertices of one training path and the radiance each has seen along the
// direction it sampled, handed to the iteration's statistics when the path ends.
class PathRecord {
public:
    // A guided vertex whose sampled direction the statistics learn from.
    struct Vertex {
        Point3f p;
        uint32_t leaf;  // p's spatial leaf in the guide (and in the statistics laid out from it)
        Vector3f d;
        float pdf;
        Color3f beta;  // the throughput after the vertex's sample
        Color3f L;     // radiance found along d so far
        Color3f fcos;  // f |cos| of d
        float bsdfPdf, guidePdf;
        bool learnsFraction;  // its leaf had a guide: the candidate fractions can be weighed
    };

    explicit PathRecord(GuideStats* stats) : stats_(stats) {}
    bool active() const { return stats_ != nullptr; }

    // Radiance c reaching the camera counts towards every recorded vertex before it, except
    // emission that the last recorded vertex's own sample hit: light sampling from that
    // vertex covers direct light, so its guide learns only the light that arrives otherwise
    // (after more bounces, or through delta lobes, where light sampling cannot go).
    void found(const Color3f& c, bool emissionHit) {
        if (!stats_) return;
        const int n = emissionHit && lastSpawned_ ? n_ - 1 : n_;
        for (int j = 0; j < n; ++j) v_[j].L += divide(c, v_[j].beta);
    }
    // The vertex that sampled the path's next ray (nullptr: it is not recorded).
    void spawned(const Vertex* v) {
        lastSpawned_ = v && n_ < kMax;
        if (lastSpawned_) v_[n_++] = *v;
    }
    // A recorded vertex whose sampled direction ended the path: it learns that nothing came.
    void absorbed(const Point3f& p, uint32_t leaf, const Vector3f& d, bool hasGuide, float pb,
                  float pg) {
        if (!stats_ || n_ >= kMax) return;
        stats_->record(leaf, p, d, 0.0f);
        if (hasGuide) stats_->recordFraction(leaf, p, 0.0f, pb, pg);
    }
    // At the path's end: every vertex's record.
    void flush() {
        if (!stats_) return;
        for (int j = 0; j < n_; ++j) {
            const Vertex& r = v_[j];
            stats_->record(r.leaf, r.p, r.d, r.L.luminance() / r.pdf);
            if (r.learnsFraction) {
                const float F = (r.L * r.fcos).luminance();  // the vertex's integrand along d
                stats_->recordFraction(r.leaf, r.p, F * F / r.pdf, r.bsdfPdf, r.guidePdf);
            }
        }
    }

private:
    static constexpr int kMax = kMaxRecordedVertices;
    static_assert(kMaxRecordsPerPath == kMax + 1, "the vertices and one absorbed record");
    GuideStats* stats_;
    Vertex v_[kMax];
    int n_ = 0;
    bool lastSpawned_ = false;  // the last recorded vertex sampled the current ray
};

// path_mis's strategies with the guide's mixture: the image's samples run on the wavefront
// renderer like path_mis's (PathTracer::guideSampling), training samples on the scalar loop
// below, which records what they find.
class PathGuided final : public PathTracer {
public:
    explicit PathGuided(const PropertyList& p)
        : PathTracer(p, {true, true, true}), trainer_(std::make_unique<GuideTrainer>()) {
        bsdfFraction_ = p.getFloat("bsdfFraction", 0.5f);
        // Above 0: cells the guide saw no light through still get BSDF samples.
        if (!(bsdfFraction_ > 0 && bsdfFraction_ <= 1))
            p.fail("bsdfFraction", "must be above 0 and at most 1");
        learnFraction_ = p.getBoolean("learnFraction", true);
        // The guide's own parameters: those a farm's coordinator reads too (guide_config.h).
        for (const GuideParameter& g : kGuideParameters) {
            if (!p.has(g.name)) continue;
            std::string why;
            setGuideParameter(trainer_->config, g.name,
                              g.integer ? double(p.getInteger(g.name)) : double(p.getFloat(g.name)),
                              &why);
            if (!why.empty()) p.fail(g.name, why);
        }
    }

    void preprocess(const Scene&) override { trainer_->startTraining(); }
    Trainable* trainable() const override { return trainer_.get(); }
    // A guide that learnt nothing (none yet, or one left out because it did not pay) samples
    // nothing but the BSDF: the image's paths are then path_mis's, on its code path.
    GuideSampling guideSampling() const override {
        const Guide* g = trainer_->guideHere();
        return {g && g->learnt() ? g : nullptr, bsdfFraction_, learnFraction_};
    }
    bool scalarOnly() const override { return trainer_->recordsHere(); }

    Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const override;

private:
    // Emission the path's ray found, escaping or on the surface it hit; false when it escaped.
    bool emissionOf(const Scene& scene, PathState& st, const Ray3f& ray, Intersection& its,
                    PathRecord& rec) const;

    float bsdfFraction_ = 0.5f;
    bool learnFraction_ = true;
    std::unique_ptr<GuideTrainer> trainer_;
};

bool PathGuided::emissionOf(const Scene& scene, PathState& st, const Ray3f& ray, Intersection& its,
                            PathRecord& rec) const {
    if (!scene.rayIntersect(ray, its)) {
        if (!scene.infiniteEmitters().empty()) {
            Color3f c = st.beta * escapedRadiance(scene, strategy(), st, ray);
            st.L += c;
            rec.found(c, true);
        }
        return false;
    }
    if (its.mesh->emitter()) {
        Color3f c = st.beta * hitRadiance(scene, strategy(), st, its, ray);
        st.L += c;
        rec.found(c, true);
    }
    return true;
}

Color3f PathGuided::Li(const Scene& scene, Sampler& sampler, const Ray3f& cameraRay) const {
    const uint32_t base = sampler.dimension() - pathdim::kFirstBounce;
    const bool lights = !scene.emitters().empty();
    // A farm unit's guide and statistics when one is bound to this thread, else the trainer's.
    const Guide* guide = trainer_->guideHere();
    GuideStats* stats = trainer_->statsHere();
    // Not trained, or nothing to sample and nothing to record: path_mis.
    if (!guide || (!stats && !guide->learnt())) return PathTracer::Li(scene, sampler, cameraRay);
    const GuideSampling guiding{guide, bsdfFraction_, learnFraction_};
    PathRecord rec(stats);
    PathState st;
    Ray3f ray = cameraRay;
    for (;;) {
        const uint32_t dim = base + pathdim::bounce(uint32_t(st.depth - 1));
        Intersection its;
        if (!emissionOf(scene, st, ray, its, rec)) break;
        if (maxDepth_ > 0 && st.depth >= maxDepth_) break;
        const BSDF& bsdf = *its.mesh->bsdf();
        const Vector3f wi = its.toLocal(-ray.d);
        const bool smooth = bsdf.hasSmoothComponent();
        const Mixture mix = mixtureAt(guiding, its, bsdf);
        if (lights && smooth) {
            Color3f c = sampleLightAt(scene, sampler, dim, its, bsdf, wi, true, st.beta,
                                      [&](const BSDFQueryRecord& b) {
                                          float pb = 0, pg = -1;
                                          return mix.pdf(b, pb, pg);
                                      });
            st.L += c;
            if (!c.isZero()) rec.found(c, false);
        }
        sampler.setDimension(dim + pathdim::kRoulette);
        if (!russianRoulette(sampler.next1D(), st.depth - 1, rrDepth_, st.beta, st.eta)) break;
        sampler.setDimension(dim + pathdim::kBsdf);
        BSDFQueryRecord b(wi);
        b.uv = its.uv;
        float pdf = 0, pb = 0, pg = -1;
        Color3f w = mix.sample(b, sampler.next2D(), pdf, pb, pg);
        const bool record = rec.active() && pdf > 0 && smooth;
        // The guide's density of the direction, for the fraction's statistics also where
        // this vertex drew from the BSDF alone.
        if (record && mix.hasGuide && pg < 0) pg = guide->pdf(mix.leaf, its.toWorld(b.wo));
        const Color3f fcos = w * pdf;
        const Point3f p = its.p;
        if (!continuePath(st, its, b, w, pdf, ray)) {
            if (record) rec.absorbed(p, mix.leaf, its.toWorld(b.wo), mix.hasGuide, pb, pg);
            break;
        }
        const PathRecord::Vertex v{p,    mix.leaf, ray.d, pdf,         st.beta, Color3f(0.0f),
                                   fcos, pb,       pg,    mix.hasGuide};
        rec.spawned(record ? &v : nullptr);
    }
    rec.flush();
    return st.L;
}

}  // namespace

TESSERA_REGISTER_CLASS(PathGuided, "path_guided");

}  // namespace tessera
