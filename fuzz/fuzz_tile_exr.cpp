// The coordinator's decoding of a worker's tile result (an EXR in memory): it must decode or
// throw tessera::Error, whatever the bytes; nothing else may escape.
#include <string>

#include "tessera/error.h"
#include "tessera/weighted_tile.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        tessera::WeightedTile t =
            tessera::decodeTileExr(std::string(reinterpret_cast<const char*>(data), size));
        // What the coordinator does next with a decoded tile: read every pixel.
        volatile float sink = 0;
        for (float v : t.rgbw) sink = sink + v;
        for (uint32_t n : t.count) sink = sink + float(n);
    } catch (const tessera::Error&) {
    }
    return 0;
}
