// A uniform job's estimated relMSE over the whole image, kept per tile: the image's value
// (job::JobImage::estimatedRelMSE, the mean of every pixel's) is the area-weighted mean of
// its tiles', and a merge changes only the tiles its splat region covers. So a log row or a
// pass's estimate rescans only the tiles merged into since the last one: O(those pixels)
// under the coordinator's lock instead of O(image) at every row.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "tessera/job/job_image.h"
#include "tessera/tiling.h"

namespace tessera::coord {

class TileEstimates {
public:
    TileEstimates() = default;
    // The job's tiles (row-major, as makeTiles cuts them, `tileSize` apart), all stale.
    TileEstimates(const std::vector<Rect>& tiles, int width, int tileSize);
    bool empty() const { return est_.empty(); }
    // The pixels of `region` (a merged result's, border included) changed.
    void touched(const Rect& region);
    // The image's estimate from `e`: NaN while some pixel has fewer than two groups.
    double image(const job::JobImage& e);
    // Whether that estimate can be trusted (job::JobImage::reliability of the whole image,
    // from its tiles' halves as image() last scanned them).
    ErrorEstimator::Reliability reliability() const;

private:
    std::vector<Rect> tiles_;
    int columns_ = 0, tileSize_ = 0;
    int64_t pixels_ = 0;
    std::vector<double> areas_;
    std::vector<ErrorEstimator::RegionEstimate> est_;  // job::JobImage::regionEstimate per tile
    bool complete_ = false;                            // image() scanned every tile it needed
    std::vector<uint8_t> stale_;
};

}  // namespace tessera::coord
