// Source of the random numbers of one camera sample. The scene holds one prototype; each
// render thread clones its own. Implementations must be pure functions of
// (seed, pixel, sample index, dimension) so that any split of the work gives the same image.
#pragma once

#include <cstdint>
#include <memory>

#include "core/vector.h"
#include "scene/object.h"

namespace tessera {

class Sampler : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::Sampler;
    ObjectType objectType() const override { return kObjectType; }

    virtual std::unique_ptr<Sampler> clone() const = 0;
    // Positions the sampler at sample `index` of pixel (px, py) under `seed`; resets the
    // dimension counter.
    virtual void startSample(uint64_t seed, uint32_t px, uint32_t py, uint64_t index) = 0;
    virtual float next1D() = 0;
    virtual Point2f next2D() = 0;

    uint32_t sampleCount() const { return sampleCount_; }
    void setSampleCount(uint32_t n) { sampleCount_ = n; }

protected:
    uint32_t sampleCount_ = 1;
};

}  // namespace tessera
