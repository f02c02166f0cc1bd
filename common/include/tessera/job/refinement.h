// Which tiles of a target-error job get more passes: the rule both the farm's coordinator
// and a local render follow, through the job's UnitBook (unit_book.h).
#pragma once

#include <cstdint>
#include <vector>

#include "tessera/rect.h"
#include "tessera/tiling.h"

namespace tessera::job {

// A target-error job's per-tile progress: passes merged and scheduled, the latest relMSE
// estimate and whether it can be trusted yet (job::JobImage::reliable).
struct TileProgress {
    const std::vector<Rect>& tiles;
    const std::vector<SampleRange>& passes;
    const std::vector<uint32_t>& merged;
    const std::vector<uint32_t>& scheduled;
    const std::vector<double>& error;
    const std::vector<uint8_t>& reliable;
    uint32_t minPasses = 0;
    double target = 0;  // the job's target relMSE
};
struct Refinement {
    bool ready = false;      // every tile has its minimum passes: targets can be set
    double imageError = -1;  // area-weighted mean of the tile errors; -1: not finite yet
    struct More {
        uint32_t tile = 0, passes = 0;
        double key = 0;  // its order in the pending set: the worst tile first
    };
    std::vector<More> more;
};
// Which tiles get how many more passes, once every tile has its minimum: tile t's error
// falls as c_t / n_t, and the image error is cheapest for a number of samples when tile
// errors are proportional to sqrt(c_t); so t's target is E·sqrt(c_t) / mean(sqrt(c)).
Refinement planRefinement(const TileProgress& p);

}  // namespace tessera::job
