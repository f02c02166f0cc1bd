#include "tessera/render/samplers/sampler.h"

#include "tessera/render/core/sampler_rng.h"

namespace tessera {

SampleId makeSampleId(uint64_t seed, uint32_t px, uint32_t py, uint64_t index) {
    return {seed, index, px, py, hashKey(seed, px, py, index)};
}

}  // namespace tessera
