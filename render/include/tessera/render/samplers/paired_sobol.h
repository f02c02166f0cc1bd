// What the sobol and zsobol samplers share: every pair of dimensions (2k, 2k+1) of a sample
// is one point of an Owen-scrambled (0,2)-sequence (sobol_sequence.h). A sampler says where
// a sample lies (Derived::locate, once per sample) and which point of pair k's sequence it
// is, with the scramble's seed (Derived::pairOf); the pair's two coordinates share both. That
// is the reference, value(); the batched draw (Derived::batch) is a SIMD kernel of
// sample_kernels.h that gives the same numbers.
#pragma once

#include "tessera/render/samplers/sampler.h"
#include "tessera/render/samplers/sobol_sequence.h"

namespace tessera {

// Samples per independent randomisation (replicate) unless a scene says otherwise: passes made
// of whole replicates are independent, so the live error estimate stays honest.
inline constexpr int kDefaultSobolReplicate = 32;

// A sample's point in the sequence of one dimension pair, and the seed of its first
// coordinate's scramble (the second's is sobol::nextSeed of it).
struct SobolPairPoint {
    uint32_t index, seed;
};

template <class Derived>
class PairedSobolSampler : public Sampler {
public:
    float value(const SampleId& id, uint32_t dim) const override {
        const Derived& self = static_cast<const Derived&>(*this);
        return coordinate(self.pairOf(self.locate(id), dim >> 1), dim & 1);
    }

    // Over SIMD lanes (sample_kernels.h, Derived::batch), with the numbers of value(); one
    // locate per lane and one pairOf per pair where the CPU has no SIMD target.
    void values(const SampleId* ids, const uint32_t* first, const uint32_t* lanes, uint32_t n,
                uint32_t count, float* out) const override {
        const Derived& self = static_cast<const Derived&>(*this);
        if (self.batch(ids, first, lanes, n, count, out)) return;
        for (uint32_t k = 0; k < n; ++k) {
            const uint32_t l = lanes[k];
            const auto point = self.locate(ids[l]);
            float* o = out + size_t(l) * count;
            const uint32_t end = first[l] + count;
            for (uint32_t d = first[l]; d < end;) {
                const SobolPairPoint pair = self.pairOf(point, d >> 1);
                if ((d & 1) == 0) {
                    *o++ = coordinate(pair, 0);
                    if (++d == end) break;
                }
                *o++ = coordinate(pair, 1);
                ++d;
            }
        }
    }

private:
    static float coordinate(const SobolPairPoint& p, uint32_t second) {
        return sobol::toFloat(second ? sobol::scrambledDim1(p.index, sobol::nextSeed(p.seed))
                                     : sobol::scrambledDim0(p.index, p.seed));
    }
};

}  // namespace tessera
