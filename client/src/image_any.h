#pragma once

#include <string>

#include "tessera/image.h"

namespace tessera::cli {

// File name of the module that reads non-EXR images (client/imageio), loaded on first use.
inline constexpr const char* kModuleFile = "libtessera-imageio.so";

// Reads an image of any format OpenImageIO knows (EXR, HDR, PFM, TIFF, PNG, ...) as linear
// RGB, so that `tessera diff` can judge against references from other renderers. EXR is
// read directly; other formats go through the OpenImageIO module, with a clear error when
// it is not installed. Formats that hold display values (PNG, JPEG, BMP, TGA, GIF: 8- or
// 16-bit sRGB by convention) are decoded from sRGB to linear; `converted`, when given, then
// says what the file held (e.g. "8-bit sRGB"), else it is left empty. TIFF, HDR and PFM are
// taken as linear.
Image readAnyImage(const std::string& path, std::string* converted = nullptr);

}  // namespace tessera::cli
