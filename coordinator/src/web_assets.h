// The dashboard's static files, compiled into the coordinator from coordinator/web/ by
// coordinator/web/embed.cmake (no front-end toolchain).
#pragma once

#include <cstddef>

namespace tessera::coord {

struct WebAsset {
    const char* path;  // URL path, e.g. "/index.html"
    const char* mime;
    const unsigned char* data;
    size_t size;
};

extern const WebAsset kWebAssets[];
extern const size_t kWebAssetCount;

}  // namespace tessera::coord
