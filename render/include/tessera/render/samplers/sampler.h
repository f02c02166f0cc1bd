// Source of the random numbers of one camera sample. The scene holds one prototype; each
// render thread clones its own. Every number is a pure function of
// (seed, pixel, sample index, dimension), so that any split of the work (tiles, passes,
// batches of paths, threads, machines) gives the same image.
//
// Two ways to draw: scalar integrators position the sampler with startSample() and take
// dimensions in order with next1D()/next2D(); the wavefront renderer keeps a SampleId per path
// and asks for one dimension of many paths at once (values()), one virtual call per batch.
#pragma once

#include <cstdint>
#include <memory>

#include "tessera/render/core/vector.h"
#include "tessera/render/scene/object.h"

namespace tessera {

// The identity of one camera sample. `key` caches a hash of the other fields for samplers
// that only need a random key (independent). A sampler's prepare() may replace key and set
// point with what it derives from the other fields once per sample.
struct SampleId {
    uint64_t seed = 0;
    uint64_t index = 0;  // sample index within the pixel
    uint32_t px = 0, py = 0;
    uint64_t key = 0;
    uint32_t point = 0;
};

SampleId makeSampleId(uint64_t seed, uint32_t px, uint32_t py, uint64_t index);

class Sampler : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Sampler;
    ObjectType objectType() const override { return kObjectType; }

    virtual std::unique_ptr<Sampler> clone() const = 0;

    // Dimension `dim` of sample `id`, in [0, 1).
    virtual float value(const SampleId& id, uint32_t dim) const = 0;
    // Once per sample, before its first values(): what the sampler derives from the sample's
    // identity for all of its dimensions, written into ids[lanes[k]] for k < n. value() does
    // not need it.
    virtual void prepare(SampleId* /*ids*/, const uint32_t* /*lanes*/, uint32_t /*n*/) const {}
    // `count` consecutive dimensions of many prepared samples, indexed by lane: for
    // i = lanes[k], k < n and j < count, out[i * count + j] = value(ids[i], first[i] + j).
    virtual void values(const SampleId* ids, const uint32_t* first, const uint32_t* lanes,
                        uint32_t n, uint32_t count, float* out) const {
        for (uint32_t k = 0; k < n; ++k) {
            uint32_t i = lanes[k];
            for (uint32_t j = 0; j < count; ++j) out[i * count + j] = value(ids[i], first[i] + j);
        }
    }

    // Positions the sampler at sample `index` of pixel (px, py) under `seed`; resets the
    // dimension counter.
    void startSample(uint64_t seed, uint32_t px, uint32_t py, uint64_t index) {
        id_ = makeSampleId(seed, px, py, index);
        dim_ = 0;
    }
    // Continues at dimension `dim` of the current sample.
    void setDimension(uint32_t dim) { dim_ = dim; }
    uint32_t dimension() const { return dim_; }
    float next1D() { return value(id_, dim_++); }
    Point2f next2D() {
        float a = value(id_, dim_);
        float b = value(id_, dim_ + 1);
        dim_ += 2;
        return {a, b};
    }

    // How the samples of a pixel depend on each other, for the error estimate: blocks of
    // this many consecutive sample indices ([k·R, (k+1)·R)) are independent of each other,
    // the samples inside one block need not be (one randomised-QMC replicate). 1: every
    // sample is independent; 0: one block holds all samples.
    virtual uint64_t replicate() const { return 1; }

    uint32_t sampleCount() const { return sampleCount_; }
    void setSampleCount(uint32_t n) { sampleCount_ = n; }

protected:
    uint32_t sampleCount_ = 1;
    SampleId id_;
    uint32_t dim_ = 0;
};

}  // namespace tessera
