#include "tessera/tiling.h"

#include <algorithm>

#include "tessera/error.h"

namespace tessera {

std::vector<Rect> makeTiles(int width, int height, int size) {
    if (width <= 0 || height <= 0) throwError("image size {}x{} is empty", width, height);
    if (size <= 0) throwError("tile size must be positive, not {}", size);
    std::vector<Rect> tiles;
    for (int y = 0; y < height; y += size)
        for (int x = 0; x < width; x += size)
            tiles.push_back({x, y, std::min(x + size, width), std::min(y + size, height)});
    return tiles;
}

std::vector<SampleRange> makePasses(uint64_t spp, uint64_t perPass) {
    if (spp == 0) throwError("the sample count must be positive");
    if (perPass == 0) perPass = std::max<uint64_t>(1, (spp + 7) / 8);
    std::vector<SampleRange> passes;
    for (uint64_t b = 0; b < spp; b += perPass) passes.push_back({b, std::min(spp, b + perPass)});
    return passes;
}

}  // namespace tessera
