// A job's merged image: every (tile, pass) result added once, in any order, into Σ w·L, Σ w
// and sample counts (the Accumulator), and into each tile's own sums.
//
// Tiles at different sample counts (target-error rendering): with a filter wider than a
// pixel, a pixel at a tile edge also holds splats of the neighbouring tile. Summing them as
// they come weights each side by its sample density, which shifts the pixel's filter footprint
// towards the side with more samples: a bias against the uniform image that no number of
// samples removes. So the buffer keeps every tile's sums apart and resolves each pixel as
// Σ_t (S_t / n_t) / Σ_t (W_t / n_t), n_t being tile t's samples per pixel: each tile's part
// of the footprint then counts as in a uniform render, whatever its sample count. With equal
// counts this is the plain merge.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "tessera/accumulator.h"
#include "tessera/image.h"
#include "tessera/rect.h"
#include "tessera/weighted_tile.h"

namespace tessera::job {

class MergeBuffer {
public:
    void reset(int width, int height);
    int width() const { return acc_.width(); }
    int height() const { return acc_.height(); }

    // Throws tessera::Error, changing nothing, when `t` cannot be added: outside the image,
    // or a tile added before with other rectangles.
    void check(const WeightedTile& t) const;
    // One (tile, pass) result as rendered (tile plus border), checked; its whole region is
    // merged.
    void add(const WeightedTile& t);

    // The image: each tile's sums divided by its samples per pixel before they are added
    // (the plain Σ w·L / Σ w when all tiles have the same sample count).
    Image resolve() const;
    // The plain merge of everything added (Σ w·L, Σ w, sample counts): for sample counts and
    // checkpoints; its resolve() is biased at the edges between tiles of different counts.
    const Accumulator& accumulator() const { return acc_; }
    // The region of the results added for the tile at `tile`'s origin; nullopt before the
    // first (every later result of the tile must have the same one).
    std::optional<Rect> regionOf(const Rect& tile) const;
    // Per pixel: Σ_t S_t/n_t (RGB), Σ_t W_t/n_t and Σ_t W_t/n_t², which the error estimate
    // needs for the merged pixel's mean and variance.
    const double* normalised(int x, int y) const {
        return &norm_[(size_t(y) * size_t(acc_.width()) + size_t(x)) * 5];
    }

    // A tile's own sums: its rectangles, its samples per pixel and Σ over its passes per
    // pixel of `region` (for checkpoints).
    struct TileSums {
        Rect tile, region;
        uint64_t spp = 0;
        std::vector<double> rgbw;
    };
    const std::vector<TileSums>& tiles() const { return tiles_; }
    std::vector<double>& normalisedSums() { return norm_; }
    const std::vector<double>& normalisedSums() const { return norm_; }
    Accumulator& accumulator() { return acc_; }
    // Puts back a tile saved from tiles(); throws when it was there already.
    void restoreTile(TileSums t);

private:
    std::vector<TileSums> tiles_;
    std::map<std::pair<int, int>, size_t> tileIndex_;  // tile origin -> tiles_ index
    // Derived per pixel, kept up to date by add: Σ S_t/n_t (RGB), Σ W_t/n_t, Σ W_t/n_t².
    std::vector<double> norm_;
    Accumulator acc_;
};

}  // namespace tessera::job
