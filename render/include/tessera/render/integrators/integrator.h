#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "tessera/render/core/ray.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class Scene;
class PathTracer;

// What an integrator reads from the scene, so the scene builds nothing else.
struct IntegratorNeeds {
    bool bsdfs = true;           // BSDF evaluation/sampling
    bool emitters = true;        // emitter sampling (area distributions over light meshes)
    bool shadingNormals = true;  // interpolated vertex normals (else face normals suffice)
    bool uvs = false;            // texture coordinates (nothing in Tessera uses them yet)
};

// What one training iteration's units render with on a farm (immutable, shared by threads):
// for path_guided, a frozen guide.
class TrainedState {
public:
    virtual ~TrainedState() = default;
};

// One unit's own statistics: what its paths recorded while it rendered with a TrainedState.
class UnitStatistics {
public:
    virtual ~UnitStatistics() = default;
    // As bytes for the coordinator (path_guided: saveStats, guiding/guide_wire.h), with the
    // iteration the unit belongs to and the paths it traced (pixels times samples per pixel).
    virtual std::string bytes(uint32_t iteration, uint64_t samples) const = 0;
};

// An integrator that learns from samples of its own before the image's (path_guided). The
// renderers run its training iterations first (render/training.h), each over the whole image
// with samples the image does not reuse; the image is then rendered by what was learnt.
//
// On a farm, the coordinator learns instead: a worker renders each unit of an iteration with
// the state the coordinator shipped (loadState), bound to the unit's thread (ThreadTraining)
// with statistics of the unit's own (statisticsFor), and returns those; the image's units
// render bound to the last state, without statistics.
class Trainable {
public:
    virtual ~Trainable() = default;
    // Forgets what an earlier render taught it: every render trains from the start, so that
    // its image does not depend on what the same scene rendered before.
    virtual void startTraining() = 0;
    // Samples per pixel of each training iteration, for an image of `imageSpp`.
    virtual std::vector<uint64_t> trainingSchedule(uint64_t imageSpp) const = 0;
    // Before iteration `k` of the schedule renders: record what its paths find.
    virtual void beginIteration(size_t k) = 0;
    // After it, of a schedule of `planned` iterations: learn from the records (no render runs
    // meanwhile). spp 0: the iteration was cut short; forget its records and keep what was
    // learnt before it. Returns false when the training ends here, before the rest of the
    // schedule.
    virtual bool endIteration(size_t k, size_t planned, uint64_t spp) = 0;
    // Why the last endIteration ended the training, for the user.
    virtual std::string whyEnded() const { return {}; }

    // The first iteration's state (nothing learnt).
    virtual std::shared_ptr<const TrainedState> initialState() const = 0;
    // The state a farm job's blob holds (path_guided: saveGuide bytes); throws tessera::Error.
    virtual std::shared_ptr<const TrainedState> loadState(std::string_view bytes) const = 0;
    // Statistics laid out for a unit that renders with `s` (a state of this integrator's).
    virtual std::unique_ptr<UnitStatistics> statisticsFor(const TrainedState& s) const = 0;
    // Until unbound (nullptr), renders on the calling thread use `s` instead of what the
    // integrator learnt itself, and record into `stats` when it is not null (statistics made
    // by statisticsFor(*s)). Both must outlive the binding. Throws tessera::Error for a state
    // or statistics of another integrator, or statistics laid out for another state.
    virtual void bindThread(const TrainedState* s, UnitStatistics* stats) const = 0;
};

// Binds a state (and statistics) to the calling thread for its lifetime (Trainable::bindThread).
class ThreadTraining {
public:
    ThreadTraining(const Trainable& t, const TrainedState& s, UnitStatistics* stats) : t_(t) {
        t.bindThread(&s, stats);
    }
    ~ThreadTraining() { t_.bindThread(nullptr, nullptr); }
    ThreadTraining(const ThreadTraining&) = delete;
    ThreadTraining& operator=(const ThreadTraining&) = delete;

private:
    const Trainable& t_;
};

class Integrator : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Integrator;
    ObjectType objectType() const override { return kObjectType; }

    virtual void preprocess(const Scene&) {}
    // Radiance arriving along `ray`.
    virtual Color3f Li(const Scene& scene, Sampler& sampler, const Ray3f& ray) const = 0;
    virtual IntegratorNeeds needs() const { return {}; }
    // Non-null for the integrators the wavefront renderer runs (render/wavefront.h).
    virtual const PathTracer* pathTracer() const { return nullptr; }
    // Non-null for integrators with training iterations. Their state lives outside the
    // integrator object, which renders see as const.
    virtual Trainable* trainable() const { return nullptr; }
};

}  // namespace tessera
