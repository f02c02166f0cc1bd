// The samplers' batched draws over SIMD lanes (sample_kernels.h). Highway compiles this file
// once per target (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks
// the best one the CPU supports on the first call.
//
// Layout: the lanes of one call are taken in blocks of kBlock. A block's sample identities
// are copied into arrays (one per field: the index and what the sampler's prepare() wrote),
// what a sample's dimensions share is computed once per block (the reversed index inside a
// replicate, the first pair's offset), then each dimension pair is computed for all lanes of the
// block at once and written to the lanes' rows of `out`. 64-bit hashing runs on 64-bit lanes; the
// scrambles, which are 32-bit, run on 32-bit lanes, twice as many per vector (the 64-bit results
// are narrowed with ConcatEven/ConcatOdd, the low and high halves of each lane).
//
// A 32-bit value held in the low half of a 64-bit lane assumes a little-endian lane order,
// which every target Debian builds Tessera for has.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "samplers/sample_kernels.cpp"
#include "tessera/render/samplers/sample_kernels.h"

#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <utility>

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the sample kernels read 32-bit halves of 64-bit lanes in little-endian order");

HWY_BEFORE_NAMESPACE();
namespace tessera::sample_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
// One lane per vector cannot hold two 32-bit halves: the samplers draw with their scalar loop
// (only CPUs without SSSE3, or compilers that cannot build the 128-bit emulation, get here).
bool IndependentValues(const SampleId*, const uint32_t*, const uint32_t*, uint32_t, uint32_t,
                       float*) {
    return false;
}
bool SobolValues(const SobolShape&, const SampleId*, const uint32_t*, const uint32_t*, uint32_t,
                 uint32_t, float*) {
    return false;
}
bool ZSobolValues(const ZSobolShape&, const SampleId*, const uint32_t*, const uint32_t*, uint32_t,
                  uint32_t, float*) {
    return false;
}
#else

using D64 = hn::ScalableTag<uint64_t>;
using D32 = hn::Repartition<uint32_t, D64>;
using DF = hn::Repartition<float, D64>;
using D8 = hn::Repartition<uint8_t, D64>;
using V64 = decltype(hn::Zero(D64()));
using V32 = decltype(hn::Zero(D32()));
using VF = decltype(hn::Zero(DF()));

// Lanes per block: a multiple of every target's 32-bit lane count.
constexpr size_t kBlock = 64;
// The golden-ratio step by which the samplers offset a key per dimension (or pair).
constexpr uint64_t kStep = 0x9e3779b97f4a7c15ULL;

// ---- 64-bit lanes ----

// SplitMix64's finaliser (sampler_rng.h's mix64).
HWY_INLINE V64 Mix64(V64 z) {
    const D64 d;
    z = hn::Xor(z, hn::ShiftRight<30>(z)) * hn::Set(d, 0xbf58476d1ce4e5b9ULL);
    z = hn::Xor(z, hn::ShiftRight<27>(z)) * hn::Set(d, 0x94d049bb133111ebULL);
    return hn::Xor(z, hn::ShiftRight<31>(z));
}

// The low halves of two vectors' 64-bit lanes, and their high halves, as one vector each.
HWY_INLINE V32 LowHalves(V64 lo, V64 hi) {
    const D32 d;
    return hn::ConcatEven(d, hn::BitCast(d, hi), hn::BitCast(d, lo));
}
HWY_INLINE V32 HighHalves(V64 lo, V64 hi) {
    const D32 d;
    return hn::ConcatOdd(d, hn::BitCast(d, hi), hn::BitCast(d, lo));
}

// ---- 32-bit lanes (sobol_sequence.h) ----

HWY_INLINE V32 ReverseBits(V32 v) {
    const D32 d;
    const D8 d8;
    // Byte order within each 32-bit lane, then the bits of each byte by nibbles.
    alignas(16) static constexpr uint8_t kByteOrder[16] = {3,  2,  1, 0, 7,  6,  5,  4,
                                                           11, 10, 9, 8, 15, 14, 13, 12};
    alignas(16) static constexpr uint8_t kNibble[16] = {0x0, 0x8, 0x4, 0xc, 0x2, 0xa, 0x6, 0xe,
                                                        0x1, 0x9, 0x5, 0xd, 0x3, 0xb, 0x7, 0xf};
    const V32 b =
        hn::BitCast(d, hn::TableLookupBytes(hn::BitCast(d8, v), hn::LoadDup128(d8, kByteOrder)));
    const auto table = hn::LoadDup128(d8, kNibble);
    const V32 nibbles = hn::Set(d, 0x0f0f0f0fu);
    const V32 lo =
        hn::BitCast(d, hn::TableLookupBytes(table, hn::BitCast(d8, hn::And(b, nibbles))));
    const V32 hi = hn::BitCast(
        d, hn::TableLookupBytes(table, hn::BitCast(d8, hn::And(hn::ShiftRight<4>(b), nibbles))));
    return hn::Or(hn::ShiftLeft<4>(lo), hi);
}

HWY_INLINE V32 ReversedOwen(V32 v, V32 seed) {
    const D32 d;
    v = hn::Xor(v, v * hn::Set(d, 0x3d20adeau));
    v = v + seed;
    v = v * hn::Or(hn::ShiftRight<16>(seed), hn::Set(d, 1u));
    v = hn::Xor(v, v * hn::Set(d, 0x05526c56u));
    return hn::Xor(v, v * hn::Set(d, 0x53a22864u));
}

HWY_INLINE V32 NextSeed(V32 x) {
    const D32 d;
    x = hn::Xor(x, hn::ShiftRight<16>(x)) * hn::Set(d, 0x7feb352du);
    x = hn::Xor(x, hn::ShiftRight<15>(x)) * hn::Set(d, 0x846ca68bu);
    return hn::Xor(x, hn::ShiftRight<16>(x));
}

// Sobol dimension 1, bit-reversed (sobol::kReversedDim1), without its tables. Reversed, the
// point of index i is the polynomial Σ_b i_b (1+x)^b over GF(2), truncated to degree 31.
// With b = 4k + s, (1+x)^b = (1+x^4)^k (1+x)^s: each nibble k of i maps to a 4-bit polynomial
// Σ_s i_{4k+s} (1+x)^s (one byte-table lookup), and (1+x^4)^k = Σ_{j ⊆ k} x^{4j} (Lucas)
// adds that nibble's image into every nibble position j whose bits are a subset of k's: a
// sum over supersets, three shift-and-XOR steps.
HWY_INLINE V32 ReversedDim1(V32 i) {
    const D32 d;
    const D8 d8;
    // (1+x)^0..3 are 0b0001, 0b0011, 0b0101, 0b1111; entry n is the XOR of those of n's bits.
    alignas(16) static constexpr uint8_t kNibbleImage[16] = {
        0x0, 0x1, 0x3, 0x2, 0x5, 0x4, 0x6, 0x7, 0xf, 0xe, 0xc, 0xd, 0xa, 0xb, 0x9, 0x8};
    const auto table = hn::LoadDup128(d8, kNibbleImage);
    const V32 nibbles = hn::Set(d, 0x0f0f0f0fu);
    const V32 lo =
        hn::BitCast(d, hn::TableLookupBytes(table, hn::BitCast(d8, hn::And(i, nibbles))));
    const V32 hi = hn::BitCast(
        d, hn::TableLookupBytes(table, hn::BitCast(d8, hn::And(hn::ShiftRight<4>(i), nibbles))));
    V32 z = hn::Or(lo, hn::ShiftLeft<4>(hi));
    z = hn::Xor(z, hn::And(hn::ShiftRight<4>(z), nibbles));
    z = hn::Xor(z, hn::And(hn::ShiftRight<8>(z), hn::Set(d, 0x00ff00ffu)));
    return hn::Xor(z, hn::ShiftRight<16>(z));
}

// sobol::toFloat: the top 24 bits as a float in [0, 1), exactly.
HWY_INLINE VF ToFloat24(V32 v24) {
    const DF df;
    const hn::RebindToSigned<D32> di;
    return hn::ConvertTo(df, hn::BitCast(di, v24)) * hn::Set(df, 0x1p-24f);
}

// Both coordinates of the points `index` of a dimension pair's sequence, scrambled with
// `seed` (the second coordinate with sobol::nextSeed of it).
HWY_INLINE void PairCoordinates(V32 index, V32 seed, float* c0, float* c1) {
    const DF df;
    const V32 x = ReverseBits(ReversedOwen(index, seed));
    const V32 y = ReverseBits(ReversedOwen(ReversedDim1(index), NextSeed(seed)));
    hn::Store(ToFloat24(hn::ShiftRight<8>(x)), df, c0);
    hn::Store(ToFloat24(hn::ShiftRight<8>(y)), df, c1);
}

// ---- the blocks ----

// A block's sample identities by field, and what its samples' dimensions share.
struct Block {
    HWY_ALIGN uint64_t index[kBlock];
    HWY_ALIGN uint64_t firstPair[kBlock];  // the pair of the first dimension
    // The sampler's prepared key (SampleId::key), with the first pair's step added.
    HWY_ALIGN uint64_t key[kBlock];
    // SampleId::point: zsobol's permuted pixel index.
    HWY_ALIGN uint64_t point[kBlock];
    HWY_ALIGN uint32_t reversed[kBlock];  // sobol: the index reversed, on 32-bit lanes
    // The coordinates of up to kPairs pairs, before they go to the lanes' rows.
    static constexpr uint32_t kPairs = 4;
    HWY_ALIGN float c0[kPairs][kBlock];
    HWY_ALIGN float c1[kPairs][kBlock];
    size_t used = 0, padded = 0;  // lanes taken; rounded up to whole vectors (zeros)
    bool anyOdd = false;          // some lane starts at an odd dimension
};

// Copies lanes [base, base + kBlock) of the call into `b`.
void gather(Block& b, const SampleId* ids, const uint32_t* first, const uint32_t* lanes,
            uint32_t base, uint32_t n) {
    const size_t vec = hn::Lanes(D32());
    b.used = std::min<size_t>(kBlock, n - base);
    b.padded = (b.used + vec - 1) / vec * vec;
    b.anyOdd = false;
    for (size_t k = 0; k < b.used; ++k) {
        const uint32_t l = lanes[base + k];
        const SampleId& id = ids[l];
        b.index[k] = id.index;
        b.key[k] = id.key;
        b.point[k] = id.point;
        b.firstPair[k] = first[l] >> 1;
        b.anyOdd |= (first[l] & 1) != 0;
    }
    // The padding repeats the last lane.
    for (size_t k = b.used; k < b.padded; ++k) {
        b.index[k] = b.index[k - 1];
        b.key[k] = b.key[k - 1];
        b.point[k] = b.point[k - 1];
        b.firstPair[k] = b.firstPair[k - 1];
    }
}

// Writes pairs p0 to p0 + pairs − 1 of the block's lanes (b.c0, b.c1) to their rows of
// `out`, a lane's row at a time.
void scatterPairs(const Block& b, const uint32_t* first, const uint32_t* lanes, uint32_t base,
                  uint32_t count, uint32_t p0, uint32_t pairs, float* out) {
    for (size_t k = 0; k < b.used; ++k) {
        const uint32_t l = lanes[base + k];
        float* o = out + size_t(l) * count;
        for (uint32_t q = 0; q < pairs; ++q) {
            // Relative dimension of the pair's first coordinate: -1 when an odd first
            // dimension starts with the second coordinate of pair 0.
            const int64_t j = int64_t(2 * (p0 + q)) - int64_t(first[l] & 1);
            if (j >= 0 && j < int64_t(count)) o[j] = b.c0[q][k];
            if (j + 1 < int64_t(count)) o[j + 1] = b.c1[q][k];
        }
    }
}

// Each pair of every lane of `b`: Policy::pairs(b, k, step, index, seed) gives the points and
// seeds of the vector of lanes at k, for the pair `step` = kStep·p past the first.
template <class Policy>
void pairValues(const Policy& policy, Block& b, const uint32_t* first, const uint32_t* lanes,
                uint32_t base, uint32_t count, float* out) {
    const size_t vec = hn::Lanes(D32());
    const uint32_t pairs = (count + (b.anyOdd ? 1 : 0) + 1) / 2;
    for (uint32_t p0 = 0; p0 < pairs; p0 += Block::kPairs) {
        const uint32_t some = std::min(Block::kPairs, pairs - p0);
        for (uint32_t q = 0; q < some; ++q) {
            const uint64_t step = kStep * (p0 + q);
            for (size_t k = 0; k < b.padded; k += vec) {
                V32 index, seed;
                policy.pairs(b, k, step, index, seed);
                PairCoordinates(index, seed, b.c0[q] + k, b.c1[q] + k);
            }
        }
        scatterPairs(b, first, lanes, base, count, p0, some, out);
    }
}

// ---- sobol ----

// The reversed index of each lane's sample inside its replicate (sobol::reversedIndex), from
// b.index, on 32-bit lanes.
HWY_INLINE void StoreReversedInside(Block& b, uint32_t bits) {
    const D64 d;
    const D32 d32;
    const size_t half = hn::Lanes(d);
    const V64 insideMask = hn::Set(d, bits >= 32 ? 0xffffffffULL : (1ULL << bits) - 1);
    for (size_t k = 0; k < b.padded; k += 2 * half) {
        const V32 inside = LowHalves(hn::And(hn::Load(d, b.index + k), insideMask),
                                     hn::And(hn::Load(d, b.index + k + half), insideMask));
        const V32 r =
            bits == 0 ? hn::Zero(d32) : ReverseBits(hn::ShiftLeftSame(inside, int(32 - bits)));
        hn::Store(r, d32, b.reversed + k);
    }
}

// sobol::shuffleIndex of the lanes' reversed indices, seeded per lane.
HWY_INLINE V32 ShuffledInside(const Block& b, size_t k, uint32_t bits, V32 seed) {
    const D32 d32;
    if (bits == 0) return hn::Zero(d32);
    return hn::ShiftRightSame(ReverseBits(ReversedOwen(hn::Load(d32, b.reversed + k), seed)),
                              int(32 - bits));
}

// Each lane's prepared key (SampleId::key) plus the step of its first pair.
HWY_INLINE void AddFirstPairStep(Block& b) {
    const D64 d;
    const size_t half = hn::Lanes(d);
    for (size_t k = 0; k < b.padded; k += half)
        hn::Store(hn::Load(d, b.key + k) +
                      (hn::Load(d, b.firstPair + k) + hn::Set(d, 1)) * hn::Set(d, kStep),
                  d, b.key + k);
}

// sobol.cpp's pairOf over lanes prepared by its prepare(): b.key holds the replicate's key.
struct SobolPolicy {
    uint32_t bits;

    void locate(Block& b) const {
        AddFirstPairStep(b);
        StoreReversedInside(b, bits);
    }

    HWY_INLINE void pairs(const Block& b, size_t k, uint64_t step, V32& index, V32& seed) const {
        const D64 d;
        const size_t half = hn::Lanes(d);
        const V64 h0 = Mix64(hn::Load(d, b.key + k) + hn::Set(d, step));
        const V64 h1 = Mix64(hn::Load(d, b.key + k + half) + hn::Set(d, step));
        seed = HighHalves(h0, h1);
        // sobol::shuffleIndex with the low half of the hash.
        index = ShuffledInside(b, k, bits, LowHalves(h0, h1));
    }
};

// ---- zsobol ----

// zsobol.cpp's pairOf over lanes prepared by its prepare(): b.key holds the randomisation's
// key, b.point the permuted pixel index.
struct ZSobolPolicy {
    uint32_t bits;

    void locate(Block& b) const {
        AddFirstPairStep(b);
        StoreReversedInside(b, bits);
    }

    // The pixel's block of the sequence, and the sample's place in it shuffled by the pair's
    // hash and the pixel.
    HWY_INLINE void pairs(const Block& b, size_t k, uint64_t step, V32& index, V32& seed) const {
        const D64 d;
        const D32 d32;
        const size_t half = hn::Lanes(d);
        const V64 h0 = Mix64(hn::Load(d, b.key + k) + hn::Set(d, step));
        const V64 h1 = Mix64(hn::Load(d, b.key + k + half) + hn::Set(d, step));
        seed = HighHalves(h0, h1);
        const V32 pixel = LowHalves(hn::Load(d, b.point + k), hn::Load(d, b.point + k + half));
        const V32 shuffle = NextSeed(hn::Xor(LowHalves(h0, h1), pixel));
        index = hn::Or(hn::ShiftLeftSame(pixel, int(bits)), ShuffledInside(b, k, bits, shuffle));
    }
};

template <class Policy>
void pairedValues(const Policy& policy, const SampleId* ids, const uint32_t* first,
                  const uint32_t* lanes, uint32_t n, uint32_t count, float* out) {
    Block b;
    for (uint32_t base = 0; base < n; base += uint32_t(kBlock)) {
        gather(b, ids, first, lanes, base, n);
        policy.locate(b);
        pairValues(policy, b, first, lanes, base, count, out);
    }
}

bool SobolValues(const SobolShape& shape, const SampleId* ids, const uint32_t* first,
                 const uint32_t* lanes, uint32_t n, uint32_t count, float* out) {
    pairedValues(SobolPolicy{shape.bits}, ids, first, lanes, n, count, out);
    return true;
}

bool ZSobolValues(const ZSobolShape& shape, const SampleId* ids, const uint32_t* first,
                  const uint32_t* lanes, uint32_t n, uint32_t count, float* out) {
    // Replicates below 16 permute digits of the pixel per pair (zsobol.cpp's pairOf): a
    // setting of few renders, drawn by the scalar loop.
    if (shape.bits < 4) return false;
    pairedValues(ZSobolPolicy{shape.bits}, ids, first, lanes, n, count, out);
    return true;
}

// ---- independent ----

// sampleDimension: mix64(key + kStep·(dimension + 1)), its top 24 bits as a float.
bool IndependentValues(const SampleId* ids, const uint32_t* first, const uint32_t* lanes,
                       uint32_t n, uint32_t count, float* out) {
    const D64 d;
    const size_t half = hn::Lanes(d);
    // One hash a number: on two 64-bit lanes, without a 64-bit multiply, the scalar loop is
    // faster.
    if (half < 4) return false;
    Block b;
    for (uint32_t base = 0; base < n; base += uint32_t(kBlock)) {
        b.used = std::min<size_t>(kBlock, n - base);
        b.padded = (b.used + 2 * half - 1) / (2 * half) * (2 * half);
        for (size_t k = 0; k < b.padded; ++k) {
            const uint32_t l = k < b.used ? lanes[base + k] : 0;
            b.key[k] = k < b.used ? ids[l].key + kStep * (uint64_t(first[l]) + 1) : 0;
        }
        // A few dimensions at a time for all lanes, then each lane's row of them in order:
        // one lane's numbers are written together rather than `count` rows apart.
        constexpr uint32_t kDims = 8;
        HWY_ALIGN float c[kDims][kBlock];
        for (uint32_t j0 = 0; j0 < count; j0 += kDims) {
            const uint32_t dims = std::min(kDims, count - j0);
            for (uint32_t j = 0; j < dims; ++j) {
                const V64 step = hn::Set(d, kStep * (j0 + j));
                for (size_t k = 0; k < b.padded; k += 2 * half) {
                    const V64 h0 = hn::ShiftRight<40>(Mix64(hn::Load(d, b.key + k) + step));
                    const V64 h1 = hn::ShiftRight<40>(Mix64(hn::Load(d, b.key + k + half) + step));
                    hn::Store(ToFloat24(LowHalves(h0, h1)), DF(), c[j] + k);
                }
            }
            for (size_t k = 0; k < b.used; ++k) {
                float* row = out + size_t(lanes[base + k]) * count + j0;
                for (uint32_t j = 0; j < dims; ++j) row[j] = c[j][k];
            }
        }
    }
    return true;
}

#endif  // HWY_TARGET == HWY_SCALAR

}  // namespace HWY_NAMESPACE
}  // namespace tessera::sample_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera::sample_kernels {

HWY_EXPORT(IndependentValues);
HWY_EXPORT(SobolValues);
HWY_EXPORT(ZSobolValues);

bool independentValues(const SampleId* ids, const uint32_t* first, const uint32_t* lanes,
                       uint32_t n, uint32_t count, float* out) {
    return HWY_DYNAMIC_DISPATCH(IndependentValues)(ids, first, lanes, n, count, out);
}

bool sobolValues(const SobolShape& shape, const SampleId* ids, const uint32_t* first,
                 const uint32_t* lanes, uint32_t n, uint32_t count, float* out) {
    return HWY_DYNAMIC_DISPATCH(SobolValues)(shape, ids, first, lanes, n, count, out);
}

bool zsobolValues(const ZSobolShape& shape, const SampleId* ids, const uint32_t* first,
                  const uint32_t* lanes, uint32_t n, uint32_t count, float* out) {
    return HWY_DYNAMIC_DISPATCH(ZSobolValues)(shape, ids, first, lanes, n, count, out);
}

}  // namespace tessera::sample_kernels
#endif  // HWY_ONCE
