// What a worker's tile result must be before it is merged: the unit's rectangle, image and
// sample range, a region the job's filter explains, and values a render can produce (finite,
// counts equal to the unit's samples, weights within what the filter can give, no negative
// sums from a non-negative filter). A result that fails is a failed attempt of the worker that
// sent it, like a render error.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "tessera/rect.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord {

// Filters reach at most this many pixels beyond their tile (their radius limit).
inline constexpr int kMaxFilterBorder = 16;

struct TileContract {
    Rect tile;
    int imageWidth = 0, imageHeight = 0;
    uint64_t sampleBegin = 0, sampleEnd = 0;
    // The region a result must cover exactly: from the job's filter facts, else from an
    // earlier merged result of the same tile; unset: any border up to kMaxFilterBorder.
    std::optional<Rect> region;
    // The filter's sample weights, when the job has its facts (filterBounds).
    bool weightsKnown = false;
    float weightMin = 0, weightMax = 1;
    // Film positions drawn from the filter: each pixel's Σ w is the sum of its valid samples'
    // weights (a non-negative filter) or their count (one with negative lobes).
    bool importance = false;
};

// The region of `tile` grown by `border` and clipped to the image.
Rect regionOf(const Rect& tile, int border, int imageWidth, int imageHeight);

// Empty when a tile EXR with this data window may be decoded for the unit, else why not.
std::string checkDataWindow(const TileContract& c, const Rect& window);
// Empty when the decoded tile is the unit's result with values a render can produce.
std::string checkTileResult(const TileContract& c, const WeightedTile& t);
// Decodes a worker's tile EXR into *out and checks it: empty when it is the unit's sound
// result, else why not. The header is read first, so that a window the unit cannot have is
// refused before the decoder allocates for it; a decoder error is a reason too.
std::string decodeResult(const TileContract& c, const std::string& exr, WeightedTile* out);

}  // namespace tessera::coord
