/* Plugin `zsobol` (sampler): Owen-scrambled Sobol points shared out over the pixels in Morton
 * order, so that neighbouring pixels' samples are stratified together and the error is
 * distributed as blue noise (Ahmed and Wonka 2020, pbrt-v4's ZSobolSampler).
 *
 * Parameters:
 *   integer sampleCount  samples per pixel (default 1)
 *   integer replicate    samples per randomisation (default 32; a power of two, 1 to 2^16)
 *
 * Sample i of pixel (x, y) is point P(x, y)·R + S(i) of one sequence per dimension pair,
 * R = `replicate`: the R samples of a pixel are an aligned block of the sequence, and so are
 * the 4R samples of an aligned 2×2 quad of pixels, the 16R of a 4×4, and so on.
 *   - P is the pixel's Morton index with each base-4 digit, from the top, through a random
 *     permutation of {0, 1, 2, 3} that a hash of the digits above it picks (pbrt-v4's
 *     GetSampleIndex). It keeps every aligned quad's block a block. It is the same for every
 *     dimension pair, so it is computed once per sample (prepare()).
 *   - S is a nested uniform scramble of i's bits (Burley's shuffle, as `sobol` takes), seeded
 *     by the pair and the pixel: it keeps every aligned 2^k of a pixel's samples a block and
 *     decorrelates the pairs, which draw different points of the pixel's block. Below
 *     R = 16 the lowest digits of P are permuted per pair as well. Each pair's
 *     coordinates are Owen-scrambled with seeds of their own (sobol_sequence.h), so a
 *     pixel's points in one pair are an independently scrambled net.
 * Scrambles and permutations are the same for all pixels of a tile of 2^T × 2^T pixels
 * (T = (32 − log2 R) / 2, the bits a 32-bit index leaves): within a tile the pixels share
 * one randomisation, and that is what correlates them. Tiles, and blocks k of R sample
 * indices ([k·R, (k+1)·R)), are independent randomisations, as `sobol`'s replicates: the
 * error estimate takes whole blocks as independent (Sampler::replicate).
 *
 * What stratifies: a pixel's R samples and every aligned 2^k of them, every dimension pair a
 * (0,2)-sequence as with `sobol`; and the pixels of an aligned quad of 2^j × 2^j pixels
 * together. Every number is a pure function of (seed, pixel, sample index, dimension, R).
 */
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/samplers/paired_sobol.h"
#include "tessera/render/samplers/sample_kernels.h"

namespace tessera {

namespace {

constexpr int kMaxReplicate = 1 << 16;
// The low bits of the index that differ from pair to pair at least: the sample's bits inside
// its block, and below this many of those, the lowest digits of the pixel's.
constexpr uint32_t kShuffledBits = 4;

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
    }
    std::unique_ptr<Sampler> clone() const override { return std::make_unique<ZSobol>(*this); }
    uint64_t replicate() const override { return replicate_; }

    // Writes each sample's randomisation key and permuted pixel index (P) into its key and
    // point, for the batched draw. Consecutive lanes of one randomisation, as the wavefront's
    // neighbouring pixels are, share the key and the digits above the highest bit in which
    // their Morton indices differ: those are taken from the lane before.
    void prepare(SampleId* ids, const uint32_t* lanes, uint32_t n) const override {
        bool have = false;
        uint64_t seed = 0, block = 0, key = 0, h = 0;
        uint32_t tx = 0, ty = 0, morton = 0, pixel = 0;
        for (uint32_t k = 0; k < n; ++k) {
            SampleId& id = ids[lanes[k]];
            const uint32_t m = mortonOf(id);
            if (!have || id.seed != seed || (id.index >> bits_) != block ||
                (id.px >> tileBits_) != tx || (id.py >> tileBits_) != ty) {
                seed = id.seed, block = id.index >> bits_;
                tx = id.px >> tileBits_, ty = id.py >> tileBits_;
                key = keyOf(id);
                h = mix64(key);
                pixel = permutedPixel(m, h, 2 * tileBits_, 0);
                have = true;
            } else if (m != morton) {
                // The digit holding the highest differing bit and every digit below it.
                const int highest = 31 - __builtin_clz(m ^ morton);
                pixel = permutedPixel(m, h, (highest & ~1) + 2, pixel);
            }
            morton = m;
            id.key = key;
            id.point = pixel;
        }
    }

private:
    friend class PairedSobolSampler<ZSobol>;

    // A sample's randomisation (seed, tile and replicate block folded into a key), its
    // permuted pixel index and its index inside the block, reversed for the shuffle.
    struct Point {
        uint64_t key;
        uint32_t pixel, reversed;
    };
    uint64_t keyOf(const SampleId& id) const {
        uint64_t key = mix64(id.seed ^ 0x2545f4914f6cdd1dULL);
        key = mix64(key ^ ((uint64_t(id.px >> tileBits_) << 32) | (id.py >> tileBits_)));
        return mix64(key ^ (id.index >> bits_));
    }
    uint32_t mortonOf(const SampleId& id) const {
        const uint32_t tileMask = (1u << tileBits_) - 1;
        return spreadBits(id.px & tileMask) | (spreadBits(id.py & tileMask) << 1);
    }
    // The Morton index m with its base-4 digits below bit `below` (even) permuted, each by
    // the permutation a hash of h and the digits above it picks; the bits from `below` up
    // are taken from `above`.
    static uint32_t permutedPixel(uint32_t m, uint64_t h, int below, uint32_t above) {
        uint32_t index = below >= 32 ? 0 : above & ~((1u << below) - 1);
        for (int shift = below - 2; shift >= 0; shift -= 2) {
            const uint32_t digit = (m >> shift) & 3;
            const uint64_t higher = uint64_t(m) >> (shift + 2);
            const uint32_t perm =
                uint32_t((mix64(higher ^ h ^ (uint64_t(shift) << 56)) >> 32) % 24);
            index |= uint32_t(kPermutations[perm][digit]) << shift;
        }
        return index;
    }
    Point locate(const SampleId& id) const {
        const uint64_t key = keyOf(id);
        const uint32_t inside = uint32_t(id.index & (replicate_ - 1));
        return {key, permutedPixel(mortonOf(id), mix64(key), 2 * tileBits_, 0),
                sobol::reversedIndex(inside, bits_)};
    }

    // The sample's point in pair `pair`'s sequence and the seed of its first coordinate's
    // scramble (the second's is nextSeed of it).
    SobolPairPoint pairOf(const Point& p, uint32_t pair) const {
        const uint64_t h = mix64(p.key + 0x9e3779b97f4a7c15ULL * (uint64_t(pair) + 1));
        uint32_t pixel = p.pixel;
        if (bits_ < kShuffledBits) {
            // With few samples per randomisation the pairs share most of the index, and a
            // shared bit of it is shared by the pairs' strata wherever the scrambles above
            // it happen not to depend on their input. The lowest digits of the pixel's index
            // are permuted per pair too, as pbrt-v4 permutes every digit.
            pixel = permutedPixel(pixel, h, int(kShuffledBits - bits_ + 1) & ~1, pixel);
        }
        // The pixel goes into the shuffle's seed through a mixer: the pairs' seeds must
        // differ from pixel to pixel in more than a shared term, which the scramble's first
        // bit would pass on to every pair alike.
        const uint32_t inside =
            sobol::shuffleIndex(p.reversed, bits_, sobol::nextSeed(uint32_t(h) ^ p.pixel));
        return {(pixel << bits_) | inside, uint32_t(h >> 32)};
    }
    bool batch(const SampleId* ids, const uint32_t* first, const uint32_t* lanes, uint32_t n,
               uint32_t count, float* out) const {
        return sample_kernels::zsobolValues({bits_}, ids, first, lanes, n, count, out);
    }

    uint64_t replicate_ = kDefaultSobolReplicate;
    uint32_t bits_ = 5;       // log2 of the replicate
    uint32_t tileBits_ = 13;  // log2 of the tile's side in pixels
};

}  // namespace

TESSERA_REGISTER_CLASS(ZSobol, "zsobol");

}  // namespace tessera
