// The batched draws of the samplers (Sampler::values) over SIMD lanes, compiled for every
// instruction set Highway targets on this architecture and picked at run time for the CPU the
// program starts on (hwy/foreach_target.h, HWY_DYNAMIC_DISPATCH). Each gives exactly the
// numbers of its sampler's scalar value(): the kernels use integer arithmetic only (64-bit
// hashes, 32-bit Owen scrambles) and one conversion of an integer below 2^24 to float, which
// is exact, so no instruction set rounds differently from another.
//
// Every function has Sampler::values' contract: for i = lanes[k], k < n and j < count,
// out[i * count + j] = value(ids[i], first[i] + j). It returns false, having written nothing,
// where the CPU has no SIMD target the build compiled (Highway's scalar fallback), or for a
// zsobol replicate below 16: the sampler then draws with its own scalar loop.
#pragma once

#include <cstdint>

#include "tessera/render/samplers/sampler.h"

namespace tessera::sample_kernels {

// What the sobol sampler's numbers depend on besides the sample: log2 of its replicate (0 to
// 32; 32 for one randomisation). Its lanes' ids must have been through its prepare(), which
// writes each sample's replicate key.
struct SobolShape {
    uint32_t bits;
};

// The zsobol sampler's: log2 of its replicate (0 to 16; the kernel draws from 4). Its lanes' ids
// must have been through its prepare(), which writes each sample's randomisation key and permuted
// pixel index.
struct ZSobolShape {
    uint32_t bits;
};

bool independentValues(const SampleId* ids, const uint32_t* first, const uint32_t* lanes,
                       uint32_t n, uint32_t count, float* out);
bool sobolValues(const SobolShape& shape, const SampleId* ids, const uint32_t* first,
                 const uint32_t* lanes, uint32_t n, uint32_t count, float* out);
bool zsobolValues(const ZSobolShape& shape, const SampleId* ids, const uint32_t* first,
                  const uint32_t* lanes, uint32_t n, uint32_t count, float* out);

}  // namespace tessera::sample_kernels
