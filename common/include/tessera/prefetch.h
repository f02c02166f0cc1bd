// A hint to the cache for loops over a tile's pixels in image-wide arrays. A tile's row is a
// short run of an array whose next row starts a whole image row later, so the hardware
// prefetcher, which follows runs, misses the start of every row; the loops that merge a result
// ask for the next row while they work on this one.
#pragma once

#include <cstddef>

namespace tessera {

inline void prefetchSpan(const void* p, size_t bytes) {
    const char* c = static_cast<const char*>(p);
    for (size_t o = 0; o < bytes; o += 64) __builtin_prefetch(c + o, 1);
}

}  // namespace tessera
