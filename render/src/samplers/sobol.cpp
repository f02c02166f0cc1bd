/* Plugin `sobol` (sampler): Owen-scrambled Sobol points, padded per pair of dimensions.
 *
 * Parameters:
 *   integer sampleCount  samples per pixel (default 1)
 *   integer replicate    samples per randomisation (default 32; a power of two, or 0)
 *
 * Dimensions 2k and 2k+1 of a pixel's samples are a base-2 (0,2)-sequence: the first two
 * Sobol dimensions, Owen-scrambled per coordinate and with the sample order shuffled by a
 * nested scramble, both keyed by (seed, pixel, k). Every pair is scrambled independently of
 * the others (pbrt-v4's padded Sobol sampler), so any path depth stays unbiased, and any
 * power-of-two number of samples of a pixel stratifies every pair as a (0,2)-sequence
 * should. The 2D decisions of a path therefore start at even dimensions
 * (integrators/path_dimensions.h).
 *
 * Replicates. Sample indices [k·R, (k+1)·R), R = `replicate`, are one randomisation of the
 * first R points; blocks k are independent of each other (their scrambles are keyed by k).
 * The samples of one block are not independent of each other, so the spread between passes
 * inside one block says nothing about the error of their mean; the spread between blocks
 * does: every rendered tile records R (WeightedTile::replicate) and the error estimate
 * (tessera::ErrorEstimator) treats only whole blocks as independent. A larger R keeps more
 * of the QMC gain (its error falls faster than 1/n within a block), a smaller one gives the
 * estimate more independent replicates; 0 makes every sample one randomisation (the most
 * gain, and no error estimate from the passes). Every number is a pure function of (seed,
 * pixel, sample index, dimension, R): any split into tiles, passes and machines draws the
 * same numbers.
 */
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/samplers/paired_sobol.h"
#include "tessera/render/samplers/sample_kernels.h"

namespace tessera {

namespace {

class Sobol final : public PairedSobolSampler<Sobol> {
public:
    explicit Sobol(const PropertyList& p) {
        int n = p.getInteger("sampleCount", 1);
        if (n <= 0) p.fail("sampleCount", "must be positive");
        sampleCount_ = uint32_t(n);
        int r = p.getInteger("replicate", kDefaultSobolReplicate);
        if (r < 0 || (r & (r - 1)) != 0)
            p.fail("replicate", "must be a power of two (or 0: one randomisation)");
        replicate_ = uint64_t(r);
        bits_ = 32;  // one randomisation: indices beyond 2^32 start new ones
        if (r > 0)
            for (bits_ = 0; (uint64_t(1) << bits_) < replicate_;) ++bits_;
    }
    std::unique_ptr<Sampler> clone() const override { return std::make_unique<Sobol>(*this); }
    uint64_t replicate() const override { return replicate_; }

    // Writes each sample's replicate key into its key, for the batched draw.
    void prepare(SampleId* ids, const uint32_t* lanes, uint32_t n) const override {
        for (uint32_t k = 0; k < n; ++k) {
            SampleId& id = ids[lanes[k]];
            id.key = keyOf(id);
        }
    }

private:
    friend class PairedSobolSampler<Sobol>;

    // A sample's replicate (folded into a key with the seed and pixel) and its index inside
    // the replicate's sequence, reversed for the shuffle.
    struct Point {
        uint64_t key;
        uint32_t reversed;
    };
    uint64_t keyOf(const SampleId& id) const {
        uint64_t key = mix64(id.seed ^ 0x5851f42d4c957f2dULL);
        key = mix64(key ^ ((uint64_t(id.px) << 32) | id.py));
        return mix64(key ^ (id.index >> bits_));
    }
    Point locate(const SampleId& id) const {
        const uint64_t inside = id.index & ((uint64_t(1) << bits_) - 1);
        return {keyOf(id), sobol::reversedIndex(uint32_t(inside), bits_)};
    }
    // The sample's point in the sequence of dimension pair `pair`, and the seed of its
    // first coordinate's scramble (the second's is nextSeed of it).
    SobolPairPoint pairOf(const Point& p, uint32_t pair) const {
        const uint64_t h = mix64(p.key + 0x9e3779b97f4a7c15ULL * (uint64_t(pair) + 1));
        return {sobol::shuffleIndex(p.reversed, bits_, uint32_t(h)), uint32_t(h >> 32)};
    }
    bool batch(const SampleId* ids, const uint32_t* first, const uint32_t* lanes, uint32_t n,
               uint32_t count, float* out) const {
        return sample_kernels::sobolValues({bits_}, ids, first, lanes, n, count, out);
    }

    uint64_t replicate_ = kDefaultSobolReplicate;
    uint32_t bits_ = 5;  // log2 of the replicate, 32 for one randomisation
};

}  // namespace

TESSERA_REGISTER_CLASS(Sobol, "sobol");

}  // namespace tessera
