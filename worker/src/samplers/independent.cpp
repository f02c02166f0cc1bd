/* Plugin `independent` (sampler): independent uniform random numbers per dimension.
 *
 * Parameters:
 *   integer sampleCount  samples per pixel (default 1)
 *
 * Every number is a hash of (seed, pixel, sample index, dimension), not a stream state, so
 * a tile rendered anywhere, in any pass split, draws the same numbers.
 */
#include "core/sampler_rng.h"
#include "samplers/sampler.h"

namespace tessera {

class Independent final : public Sampler {
public:
    explicit Independent(const PropertyList& p) {
        int n = p.getInteger("sampleCount", 1);
        if (n <= 0) p.fail("sampleCount", "must be positive");
        sampleCount_ = uint32_t(n);
    }
    std::unique_ptr<Sampler> clone() const override {
        return std::make_unique<Independent>(*this);
    }
    void startSample(uint64_t seed, uint32_t px, uint32_t py, uint64_t index) override {
        key_ = hashKey(seed, px, py, index);
        dim_ = 0;
    }
    float next1D() override { return sampleDimension(key_, dim_++); }
    Point2f next2D() override {
        float a = sampleDimension(key_, dim_++);
        float b = sampleDimension(key_, dim_++);
        return {a, b};
    }

private:
    uint64_t key_ = 0;
    uint32_t dim_ = 0;
};

TESSERA_REGISTER_CLASS(Independent, "independent");

}  // namespace tessera
