// Counter-based randomness: every random number is a pure function of
// (seed, pixel, sample index, dimension), so that any split of an image into tiles and of
// its samples into passes draws exactly the same numbers for the same sample.
#pragma once

#include <cstdint>

namespace tessera {

// SplitMix64 finaliser: a bijective 64-bit mixer with good avalanche.
inline uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

// hashKey in two steps, for callers that draw many samples of one pixel: the part every
// sample of the pixel shares, then the sample's own.
inline uint64_t pixelKey(uint64_t seed, uint32_t px, uint32_t py) {
    return mix64(mix64(seed ^ 0x9e3779b97f4a7c15ULL) ^ ((uint64_t(px) << 32) | py));
}
inline uint64_t sampleKey(uint64_t pixel, uint64_t sampleIndex) {
    return mix64(pixel ^ sampleIndex);
}
inline uint64_t hashKey(uint64_t seed, uint32_t px, uint32_t py, uint64_t sampleIndex) {
    return sampleKey(pixelKey(seed, px, py), sampleIndex);
}

// Uniform float in [0, 1) from the top 24 bits: exactly representable, never 1.0.
inline float toUnitFloat(uint64_t bits) { return float(bits >> 40) * 0x1p-24f; }

// The random number for one dimension of one sample: stateless.
inline float sampleDimension(uint64_t sampleKey, uint32_t dimension) {
    return toUnitFloat(mix64(sampleKey + 0x9e3779b97f4a7c15ULL * (uint64_t(dimension) + 1)));
}

}  // namespace tessera
