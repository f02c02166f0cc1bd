#pragma once

#include <string>

#include "tessera/image.h"

namespace tessera::cli {

// Reads an image of any format OpenImageIO knows (EXR, HDR, PFM, TIFF, PNG, ...) as linear
// RGB, so that `tessera diff` can judge against references from other renderers.
Image readAnyImage(const std::string& path);

}  // namespace tessera::cli
