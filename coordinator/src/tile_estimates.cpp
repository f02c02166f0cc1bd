#include "tile_estimates.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tessera::coord {

TileEstimates::TileEstimates(const std::vector<Rect>& tiles, int width, int tileSize)
    : tiles_(tiles),
      columns_(tileSize > 0 ? (width + tileSize - 1) / tileSize : 0),
      tileSize_(tileSize),
      est_(tiles.size()),
      stale_(tiles.size(), 1) {
    for (const Rect& r : tiles_) {
        pixels_ += r.area();
        areas_.push_back(double(r.area()));
    }
}

void TileEstimates::touched(const Rect& region) {
    if (tiles_.empty() || region.empty() || columns_ <= 0) return;
    const int rows = int((tiles_.size() + size_t(columns_) - 1) / size_t(columns_));
    // The grid cells the region overlaps, clipped to the image's tiles.
    const int x0 = std::max(0, region.x0 / tileSize_);
    const int y0 = std::max(0, region.y0 / tileSize_);
    const int x1 = std::min(columns_ - 1, (region.x1 - 1) / tileSize_);
    const int y1 = std::min(rows - 1, (region.y1 - 1) / tileSize_);
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) stale_[size_t(y) * size_t(columns_) + size_t(x)] = 1;
}

double TileEstimates::image(const job::JobImage& e) {
    complete_ = false;
    if (tiles_.empty() || pixels_ == 0) return std::numeric_limits<double>::quiet_NaN();
    double sum = 0;
    for (size_t t = 0; t < tiles_.size(); ++t) {
        if (stale_[t]) {
            est_[t] = e.regionEstimate(tiles_[t]);
            // Stays stale while some pixel lacks its groups: rescanned at the next call.
            if (std::isnan(est_[t].relMSE)) return est_[t].relMSE;
            stale_[t] = 0;
        }
        sum += est_[t].relMSE * areas_[t];
    }
    complete_ = true;
    return sum / double(pixels_);
}

ErrorEstimator::Reliability TileEstimates::reliability() const {
    if (!complete_) return ErrorEstimator::Reliability::TooFewGroups;
    // The image's estimates are the area-weighted means of its tiles' (each a mean over
    // pixels).
    return ErrorEstimator::RegionEstimate::mean(est_, areas_).reliability();
}

}  // namespace tessera::coord
