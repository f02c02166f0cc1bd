// The base-2 (0,2)-sequence of the first two Sobol dimensions and its hash-based Owen
// scrambling (Burley 2020, "Practical Hash-based Owen Scrambling"), as pbrt-v4's samplers use
// them. Any aligned block of 2^m consecutive indices of this sequence is a (0,m,2)-net: every
// elementary interval of area 2^-m (2^a × 2^b cells, a + b = m) holds exactly one point. An
// Owen scramble of each coordinate, and a nested scramble of the index, keep that property
// while making every point uniformly distributed.
//
// Values are 32-bit fractions (bit 31 = 1/2). An Owen scramble flips every bit by a hash of
// the bits above it; on the bit-reversed value that is a hash in which every bit depends
// only on the bits below it, which multiplication by even constants and addition provide
// (pbrt-v4's FastOwenScrambler). The functions below work on reversed values where that
// saves reversals.
#pragma once

#include <cstdint>

namespace tessera::sobol {

inline uint32_t reverseBits(uint32_t v) {
    v = ((v >> 1) & 0x55555555u) | ((v & 0x55555555u) << 1);
    v = ((v >> 2) & 0x33333333u) | ((v & 0x33333333u) << 2);
    v = ((v >> 4) & 0x0f0f0f0fu) | ((v & 0x0f0f0f0fu) << 4);
    v = ((v >> 8) & 0x00ff00ffu) | ((v & 0x00ff00ffu) << 8);
    return (v >> 16) | (v << 16);
}

// Owen scramble in the reversed domain: bit k of the result depends on bits 0..k of `v`.
inline uint32_t reversedOwen(uint32_t v, uint32_t seed) {
    v ^= v * 0x3d20adeau;
    v += seed;
    v *= (seed >> 16) | 1u;
    v ^= v * 0x05526c56u;
    v ^= v * 0x53a22864u;
    return v;
}

// Sobol dimension 1 bit-reversed, by bytes of the index. Its generator matrix columns are
// the binomial coefficients mod 2 (column k = column k−1 XOR itself shifted right by one,
// from 0x80000000); reversed, the point is the XOR of the reversed columns of the index's
// set bits, tabulated per byte.
struct ReversedDim1 {
    uint32_t byte[4][256];
    constexpr ReversedDim1() : byte() {
        uint32_t col[32] = {};
        uint32_t c = 0x80000000u;
        for (int k = 0; k < 32; ++k) {
            uint32_t r = 0;
            for (int b = 0; b < 32; ++b)
                if (c & (1u << b)) r |= 1u << (31 - b);
            col[k] = r;
            c ^= c >> 1;
        }
        for (int t = 0; t < 4; ++t)
            for (int v = 0; v < 256; ++v) {
                uint32_t x = 0;
                for (int b = 0; b < 8; ++b)
                    if (v & (1 << b)) x ^= col[8 * t + b];
                byte[t][v] = x;
            }
    }
    uint32_t operator()(uint32_t i) const {
        return byte[0][i & 255] ^ byte[1][(i >> 8) & 255] ^ byte[2][(i >> 16) & 255] ^
               byte[3][i >> 24];
    }
};
inline constexpr ReversedDim1 kReversedDim1{};

// Point i of dimension 0 (the van der Corput sequence, i.e. i bit-reversed) and of dimension
// 1, each Owen-scrambled with its own seed, as 32-bit fractions.
inline uint32_t scrambledDim0(uint32_t i, uint32_t seed) {
    return reverseBits(reversedOwen(i, seed));
}
inline uint32_t scrambledDim1(uint32_t i, uint32_t seed) {
    return reverseBits(reversedOwen(kReversedDim1(i), seed));
}

// A nested uniform scramble of an index of `bits` bits (0..32): a permutation of
// [0, 2^bits) that maps every aligned block of 2^m indices onto an aligned block of 2^m, so
// that any 2^m consecutive scrambled indices starting at a multiple of 2^m are still one
// block of the sequence (Burley's shuffle: the index's digits, most significant first,
// Owen-scrambled). It takes the index as reversedIndex(i, bits), which does not depend on
// the seed, so that a caller scrambling one index many times reverses it once.
inline uint32_t reversedIndex(uint32_t i, uint32_t bits) {
    return bits == 0 ? 0 : reverseBits(i << (32 - bits));
}
inline uint32_t shuffleIndex(uint32_t reversed, uint32_t bits, uint32_t seed) {
    // The bits above `bits` of the reversed index were zero; scrambled they are not, and
    // the shift drops them.
    return bits == 0 ? 0 : reverseBits(reversedOwen(reversed, seed)) >> (32 - bits);
}

// A second 32-bit seed from a first one (Wellons' lowbias32 mixer: a bijection, so distinct
// seeds stay distinct).
inline uint32_t nextSeed(uint32_t x) {
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    return x ^ (x >> 16);
}

// A 32-bit fraction as a float in [0, 1), truncated to 24 bits: rounding to nearest would
// move a point just below a cell edge k/2^m onto the edge, into the next cell, and break the
// stratification (and could give 1.0).
inline float toFloat(uint32_t v) { return float(v >> 8) * 0x1p-24f; }

}  // namespace tessera::sobol
