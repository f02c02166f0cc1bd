// The coordinator's decoding of a worker's tile result (an EXR in memory): it must decode or
// throw tessera::Error, whatever the bytes; nothing else may escape.
#include <string>

#include "tessera/error.h"
#include "tessera/weighted_tile.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        // A valid header may still declare a data window of up to 65536x65536 pixels, which
        // decodeTileExr allocates before reading: the coordinator must compare the window
        // with the lease's first (it knows the expected rectangle). Past a few million pixels
        // here, only the libFuzzer memory limit would be tested.
        if (tessera::peekTileExrDataWindow(std::string(reinterpret_cast<const char*>(data), size))
                .area() > (int64_t(1) << 22))
            return 0;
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
