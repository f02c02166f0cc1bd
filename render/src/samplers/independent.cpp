/* Plugin `independent` (sampler): independent uniform random numbers per dimension.
 *
 * Parameters:
 *   integer sampleCount  samples per pixel (default 1)
 *
 * Every number is a hash of (seed, pixel, sample index, dimension), not a stream state, so
 * a tile rendered anywhere, in any pass split, draws the same numbers.
 */
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/samplers/sample_kernels.h"
#include "tessera/render/samplers/sampler.h"

namespace tessera {

class Independent final : public Sampler {
public:
    explicit Independent(const PropertyList& p) {
        int n = p.getInteger("sampleCount", 1);
        if (n <= 0) p.fail("sampleCount", "must be positive");
        sampleCount_ = uint32_t(n);
    }
    std::unique_ptr<Sampler> clone() const override { return std::make_unique<Independent>(*this); }
    float value(const SampleId& id, uint32_t dim) const override {
        return sampleDimension(id.key, dim);
    }
    void values(const SampleId* ids, const uint32_t* first, const uint32_t* lanes, uint32_t n,
                uint32_t count, float* out) const override {
        if (sample_kernels::independentValues(ids, first, lanes, n, count, out)) return;
        for (uint32_t k = 0; k < n; ++k) {
            uint32_t i = lanes[k];
            for (uint32_t j = 0; j < count; ++j)
                out[i * count + j] = sampleDimension(ids[i].key, first[i] + j);
        }
    }
};

TESSERA_REGISTER_CLASS(Independent, "independent");

}  // namespace tessera
