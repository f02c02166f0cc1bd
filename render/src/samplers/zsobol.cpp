/* Plugin `zsobol` (sampler): Owen-scrambled Sobol points shared out over the pixels in Morton
 * order, so that neighbouring pixels' samples are stratified together and the error is
 * distributed as blue noise (Ahmed and Wonka 2020, pbrt-v4's ZSobolSampler).
 *
 * Parameters:
 *   integer sampleCount  samples per pixel (default 1)
 *   integer replicate    samples per randomisation (default 32; a power of two, 1 to 2^16)
 *
 * Sample i of pixel (x, y) is point Morton(x, y)·R + i of one sequence per dimension pair,
 * R = `replicate`: the R samples of a pixel are an aligned block of the sequence, and so are
 * the 4R samples of an aligned 2×2 quad of pixels, the 16R of a 4×4, and so on. The index
 * goes through a random permutation of its base-4 digits (each digit permuted by a hash of
 * the digits above it, of the seed and of the pair; pbrt-v4's GetSampleIndex), which keeps
 * every such block a block and decorrelates the pairs, and every coordinate is Owen-scrambled
 * (sobol_sequence.h). Scrambles and permutations are the same for all pixels of a tile of
 * 2^T × 2^T pixels (T = (32 − log2 R) / 2, the bits a 32-bit index leaves): within a tile
 * the pixels share one randomisation, and that is what correlates them. Tiles, and blocks k
 * of R sample indices ([k·R, (k+1)·R)), are independent randomisations, as `sobol`'s
 * replicates: the error estimate takes whole blocks as independent (Sampler::replicate).
 *
 * What stratifies: a pixel's R samples and every aligned 2^k of them with k of the parity of
 * log2 R (the permutation moves base-4 digits as a whole), every dimension pair a
 * (0,2)-sequence as with `sobol`; and the pixels of an aligned quad of 2^j × 2^j pixels
 * together. Every number is a pure function of (seed, pixel, sample index, dimension, R).
 */
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/samplers/paired_sobol.h"
#include "tessera/render/samplers/sample_kernels.h"

namespace tessera {

namespace {

constexpr int kMaxReplicate = 1 << 16;

// The 24 permutations of {0, 1, 2, 3}.
constexpr uint8_t kPermutations[24][4] = {
    {0, 1, 2, 3}, {0, 1, 3, 2}, {0, 2, 1, 3}, {0, 2, 3, 1}, {0, 3, 2, 1}, {0, 3, 1, 2},
    {1, 0, 2, 3}, {1, 0, 3, 2}, {1, 2, 0, 3}, {1, 2, 3, 0}, {1, 3, 2, 0}, {1, 3, 0, 2},
    {2, 1, 0, 3}, {2, 1, 3, 0}, {2, 0, 1, 3}, {2, 0, 3, 1}, {2, 3, 0, 1}, {2, 3, 1, 0},
    {3, 1, 2, 0}, {3, 1, 0, 2}, {3, 2, 1, 0}, {3, 2, 0, 1}, {3, 0, 2, 1}, {3, 0, 1, 2}};

// Bits of x spread to the even positions (x < 2^16).
inline uint32_t spreadBits(uint32_t x) {
    x &= 0x0000ffffu;
    x = (x | (x << 8)) & 0x00ff00ffu;
    x = (x | (x << 4)) & 0x0f0f0f0fu;
    x = (x | (x << 2)) & 0x33333333u;
    x = (x | (x << 1)) & 0x55555555u;
    return x;
}

class ZSobol final : public PairedSobolSampler<ZSobol> {
public:
    explicit ZSobol(const PropertyList& p) {
        int n = p.getInteger("sampleCount", 1);
        if (n <= 0) p.fail("sampleCount", "must be positive");
        sampleCount_ = uint32_t(n);
        int r = p.getInteger("replicate", kDefaultSobolReplicate);
        if (r < 1 || r > kMaxReplicate || (r & (r - 1)) != 0)
            p.fail("replicate", "must be a power of two from 1 to 65536");
        replicate_ = uint64_t(r);
        for (bits_ = 0; (uint64_t(1) << bits_) < replicate_;) ++bits_;
        tileBits_ = (32 - bits_) / 2;
        totalBits_ = 2 * tileBits_ + bits_;
    }
    std::unique_ptr<Sampler> clone() const override { return std::make_unique<ZSobol>(*this); }
    uint64_t replicate() const override { return replicate_; }

private:
    friend class PairedSobolSampler<ZSobol>;

    // A sample's randomisation (seed, tile and replicate block folded into a key) and its
    // position in that randomisation's sequence before the digit permutation.
    struct Point {
        uint64_t key;
        uint32_t morton;
    };
    Point locate(const SampleId& id) const {
        const uint32_t tileMask = (1u << tileBits_) - 1;
        const uint64_t block = id.index >> bits_;
        const uint32_t inside = uint32_t(id.index & (replicate_ - 1));
        uint64_t key = mix64(id.seed ^ 0x2545f4914f6cdd1dULL);
        key = mix64(key ^ ((uint64_t(id.px >> tileBits_) << 32) | (id.py >> tileBits_)));
        key = mix64(key ^ block);
        const uint32_t m = (spreadBits(id.px & tileMask) | (spreadBits(id.py & tileMask) << 1));
        return {key, (m << bits_) | inside};
    }

    // The permuted index of the sample in pair `pair`'s sequence and the seed of its first
    // coordinate's scramble (the second's is nextSeed of it).
    SobolPairPoint pairOf(const Point& p, uint32_t pair) const {
        const uint64_t h = mix64(p.key + 0x9e3779b97f4a7c15ULL * (uint64_t(pair) + 1));
        const uint32_t m = p.morton;
        uint32_t index = 0;
        // Base-4 digits from the top; with an odd number of bits the lowest is one bit.
        const int low = int(totalBits_ & 1);
        for (int shift = int(totalBits_) - 2; shift >= low; shift -= 2) {
            const uint32_t digit = (m >> shift) & 3;
            const uint64_t higher = uint64_t(m) >> (shift + 2);
            const uint32_t perm =
                uint32_t((mix64(higher ^ h ^ (uint64_t(shift) << 56)) >> 32) % 24);
            index |= uint32_t(kPermutations[perm][digit]) << shift;
        }
        if (low) index |= (m & 1) ^ uint32_t(mix64((m >> 1) ^ h ^ 0x8000000000000000ULL) & 1);
        return {index, uint32_t(h >> 32)};
    }
    bool batch(const SampleId* ids, const uint32_t* first, const uint32_t* lanes, uint32_t n,
               uint32_t count, float* out) const {
        return sample_kernels::zsobolValues({bits_, tileBits_, totalBits_}, ids, first, lanes, n,
                                            count, out);
    }

    uint64_t replicate_ = kDefaultSobolReplicate;
    uint32_t bits_ = 5;       // log2 of the replicate
    uint32_t tileBits_ = 13;  // log2 of the tile's side in pixels
    uint32_t totalBits_ = 31;
};

}  // namespace

TESSERA_REGISTER_CLASS(ZSobol, "zsobol");

}  // namespace tessera
