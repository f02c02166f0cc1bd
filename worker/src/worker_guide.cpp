// The units of path_guided jobs (docs/guiding.md, "On a farm"): the guide a unit renders with,
// fetched once per digest like any blob and kept loaded for the job's next units; a training
// unit's samples from the training seed, recorded into statistics of its own.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "tessera/error.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/training.h"
#include "tessera/render/scene/scene.h"
#include "unit_log.h"
#include "worker.h"

namespace tessera::workersvc {

namespace {

// Guides kept loaded: the current one of each of a few jobs.
constexpr size_t kLoadedGuides = 4;

}  // namespace

std::shared_ptr<const TrainedState> Worker::guideState(const v1::WorkUnit& u, const Trainable& t) {
    const bool first = !u.guide().has_digest();
    const Digest d = first ? Digest{} : farm::fromProto(u.guide().digest());
    const std::string key = u.job_id() + "/" + d.sha256;
    std::lock_guard<std::mutex> g(guideMu_);
    for (auto it = guides_.begin(); it != guides_.end(); ++it)
        if (it->first == key) {
            guides_.splice(guides_.end(), guides_, it);
            return guides_.back().second;
        }
    std::shared_ptr<const TrainedState> s;
    if (first) {
        s = t.initialState();
    } else {
        if (!isValidSha256Hex(d.sha256)) throwError("the unit names a malformed guide digest");
        const auto f0 = Clock::now();
        const bool cached = blobs_.has(d);
        if (!cached) {
            fetchBlob(d);
            spdlog::info("worker={} job={} event=guide-fetched guide={}", workerId_, u.job_id(),
                         d.str());
        }
        s = t.loadState(blobs_.read(d));
        if (UnitLog* log = UnitLog::current())
            log->info("guide {}: {} ({} bytes), loaded in {:.3f} s", d.sha256.substr(0, 12),
                      cached ? "cached" : "fetched", d.size,
                      std::chrono::duration<double>(Clock::now() - f0).count());
    }
    guides_.emplace_back(key, s);
    if (guides_.size() > kLoadedGuides) guides_.pop_front();
    return s;
}

GuidedUnit Worker::prepareGuide(const v1::WorkUnit& u, const Scene& scene) {
    GuidedUnit g;
    const Trainable* t = scene.integrator()->trainable();
    if (!u.has_guide()) {
        // Each unit would otherwise learn a guide of its own: the image would depend on the
        // split.
        if (t)
            throwError(
                "integrator {} trains before it renders, and the coordinator sent no "
                "guide with the unit (a coordinator that does not train guides)",
                scene.integrator()->pluginName());
        return g;
    }
    if (!t)
        throwError("the unit carries a guide, but integrator {} does not train",
                   scene.integrator()->pluginName());
    g.trainable = t;
    g.state = guideState(u, *t);
    g.training = u.guide().training();
    if (g.training) g.stats = t->statisticsFor(*g.state);
    if (UnitLog* log = UnitLog::current()) {
        if (g.training)
            log->info("training iteration {}: statistics recorded for the coordinator",
                      u.guide().iteration());
        else
            log->info("image unit, rendered with the job's last guide");
    }
    return g;
}

uint64_t GuidedUnit::seed(uint64_t imageSeed) const {
    return training ? trainingSeed(imageSeed) : imageSeed;
}

std::unique_ptr<ThreadTraining> GuidedUnit::bind() const {
    if (!trainable) return nullptr;
    return std::make_unique<ThreadTraining>(*trainable, *state, stats.get());
}

}  // namespace tessera::workersvc
