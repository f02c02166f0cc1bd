// A reference image as a job carries it (`tessera submit --reference`): in the tile format
// (docs/tile-format.md) as one tile covering the whole image with weight 1 and one sample per
// pixel, so that the coordinator reads it with the tile decoder it already hardens against
// hostile input, instead of letting OpenEXR read whatever EXR a client sends.
#pragma once

#include <string>

#include "tessera/image.h"

namespace tessera::farm {

std::string encodeReference(const Image& img);
// Throws tessera::Error unless `bytes` are a reference of a width x height image with finite,
// non-negative values.
Image decodeReference(const std::string& bytes, int width, int height);

}  // namespace tessera::farm
