// The unit of work a render produces and the farm ships: for every pixel of a tile plus its
// filter border, Σ w·L per channel, Σ w, and the number of camera samples that originated in
// the pixel. Tiles merge by adding; the image is Σ w·L / Σ w, divided once at the end.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "tessera/rect.h"

namespace tessera {

struct WeightedTile {
    Rect tile;    // the pixels whose samples this tile holds
    Rect region;  // tile grown by the filter border, clipped to the image: what is stored
    int imageWidth = 0, imageHeight = 0;
    uint64_t sampleBegin = 0, sampleEnd = 0;  // samples [begin, end) of every pixel
    // The sampler's independence structure (Sampler::replicate): sample blocks
    // [k·R, (k+1)·R) are independent randomisations; 1 = every sample, 0 = one for all.
    uint64_t replicate = 1;
    // Per pixel of `region`, row-major: R, G, B, W.
    std::vector<float> rgbw;
    // Per pixel of `region`: camera samples that started in this pixel.
    std::vector<uint32_t> count;
    uint64_t invalidSamples = 0;

    void allocate(const Rect& tile, int border, int imageW, int imageH);
    size_t index(int x, int y) const {
        return size_t(y - region.y0) * size_t(region.width()) + size_t(x - region.x0);
    }
    size_t pixelCount() const { return size_t(region.area()); }
};

// How a tile's pixels are stored. ZIP halves the bytes of a typical tile but costs more CPU
// to write than a fast unit takes to render (tileCompressionFor); the decoder reads both.
enum class TileCompression { Zip, None };
// ZIP unless writing it would cost more than about 1% of `renderSeconds` (the unit's
// render time) for a tile of `pixels` pixels.
TileCompression tileCompressionFor(double renderSeconds, size_t pixels);

// Encodes a tile as an OpenEXR file in memory: float channels R, G, B, W, and uint N, with
// the rectangles and the sample range in header attributes (see docs/tile-format.md).
std::string encodeTileExr(const WeightedTile& t, TileCompression c = TileCompression::Zip);
// Reads only the header of a tile EXR and returns its data window: the pixels decodeTileExr
// will allocate, to compare with what the caller expects before paying for them. Throws
// tessera::Error on a header OpenEXR must not see (attribute sizes beyond the file, multi-part
// or deep files, windows outside the image or beyond 65536 pixels a side).
Rect peekTileExrDataWindow(const std::string& bytes);
// Decodes and validates (throws tessera::Error on anything malformed).
WeightedTile decodeTileExr(const std::string& bytes);
// The same with one walk of the header for both: `checkWindow` sees the data window before
// any pixel is allocated, and what it returns, unless empty, is thrown as the error.
WeightedTile decodeTileExr(const std::string& bytes,
                           const std::function<std::string(const Rect&)>& checkWindow);

// OpenEXR's writer and reader behind encodeTileExr and decodeTileExr. Those two write
// uncompressed tiles, and read uncompressed and ZIP tiles of a tile's layout, themselves
// (OpenEXR's per-file setup and value-by-value copy cost more than the rest of a small unit's
// handling) and leave everything else to these; the tests check that both give the same
// bytes and the same tiles.
namespace tile_exr_detail {
std::string encodeWithOpenExr(const WeightedTile& t, TileCompression c);
WeightedTile decodeWithOpenExr(const std::string& bytes);
// The tile, if `bytes` are exactly what encodeTileExr writes uncompressed (the tessera.*
// attributes aside, which it checks as decodeTileExr does); nothing if not.
std::optional<WeightedTile> decodePlain(const std::string& bytes);
// The same for a ZIP or ZIPS tile of the layout OpenEXR writes for a tile (its compressed
// bytes as any writer made them).
std::optional<WeightedTile> decodeZip(const std::string& bytes);
}  // namespace tile_exr_detail

}  // namespace tessera
