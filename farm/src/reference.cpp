#include "tessera/farm/reference.h"

#include <cmath>

#include "tessera/error.h"
#include "tessera/weighted_tile.h"

namespace tessera::farm {

std::string encodeReference(const Image& img) {
    WeightedTile t;
    t.allocate(Rect{0, 0, img.width, img.height}, 0, img.width, img.height);
    t.sampleBegin = 0;
    t.sampleEnd = 1;
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = img.rgb[i * 3 + c];
        t.rgbw[i * 4 + 3] = 1.0f;
        t.count[i] = 1;
    }
    return encodeTileExr(t);
}

Image decodeReference(const std::string& bytes, int width, int height) {
    const Rect whole{0, 0, width, height};
    // The header first: nothing is allocated for a window other than the job's image.
    if (!(peekTileExrDataWindow(bytes) == whole))
        throwError("the reference is not of the job's {}x{} image", width, height);
    WeightedTile t = decodeTileExr(bytes);
    if (t.imageWidth != width || t.imageHeight != height || !(t.region == whole) ||
        !(t.tile == whole))
        throwError("the reference is not of the job's {}x{} image", width, height);
    Image img(width, height);
    for (size_t i = 0; i < t.pixelCount(); ++i)
        for (int c = 0; c < 3; ++c) {
            const float v = t.rgbw[i * 4 + c];
            if (!std::isfinite(v) || v < 0)
                throwError("the reference holds a value of {} at pixel ({}, {})", v,
                           int(i % size_t(width)), int(i / size_t(width)));
            img.rgb[i * 3 + c] = v;
        }
    return img;
}

}  // namespace tessera::farm
