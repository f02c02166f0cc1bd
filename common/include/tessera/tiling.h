// How a job is cut: the image into tiles, the sample budget into passes. The coordinator and
// the local renderer use the same cut, so their images agree.
#pragma once

#include <cstdint>
#include <vector>

#include "tessera/rect.h"

namespace tessera {

// Reconstruction filters reach at most this many pixels, so a tile's border (the pixels its
// samples reach beyond it) is never wider: the renderer checks scenes against it, the
// coordinator the tiles workers return.
inline constexpr int kMaxFilterRadius = 16;

// Row-major tiles of `size` pixels (the last row/column may be smaller).
std::vector<Rect> makeTiles(int width, int height, int size);

struct SampleRange {
    uint64_t begin = 0, end = 0;
    uint64_t count() const { return end - begin; }
};
// Consecutive ranges of `perPass` samples covering [0, spp); perPass 0 means "about 8 passes".
std::vector<SampleRange> makePasses(uint64_t spp, uint64_t perPass);

}  // namespace tessera
