#include "tessera/job/refinement.h"

#include <algorithm>
#include <cmath>

namespace tessera::job {

Refinement planRefinement(const TileProgress& p) {
    Refinement r;
    const uint32_t nTiles = uint32_t(p.tiles.size()), nPasses = uint32_t(p.passes.size());
    for (uint32_t m : p.merged)
        if (m < p.minPasses || m == 0) return r;  // targets need every tile's error
    r.ready = true;
    const double E = p.target;
    // Targets rest on every tile's estimate; a tile has none while it lacks independent
    // groups (a randomised-QMC sampler's replicates span several passes).
    bool estimated = true;
    double sumA = 0, sumARoot = 0, sumAErr = 0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        double a = double(p.tiles[t].area());
        double n = double(p.passes[p.merged[t] - 1].end);
        sumA += a;
        if (!std::isfinite(p.error[t])) {
            estimated = false;
            continue;
        }
        sumAErr += a * p.error[t];
        sumARoot += a * std::sqrt(std::max(p.error[t], 0.0) * n);
    }
    r.imageError = estimated ? sumAErr / sumA : -1.0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        if (p.scheduled[t] != p.merged[t] || p.scheduled[t] >= nPasses) continue;
        const uint32_t left = nPasses - p.scheduled[t];
        if (!std::isfinite(p.error[t])) {
            // No estimate yet: as many passes again as it has, so that its groups fill up
            // as fast as the tiles beside it.
            r.more.push_back({t, std::min(p.merged[t], left), -1.0});
            continue;
        }
        double n = double(p.passes[p.merged[t] - 1].end);
        // Without every tile's estimate the tiles aim at the image's target itself.
        double target =
            estimated && sumARoot > 0 ? E * std::sqrt(p.error[t] * n) * sumA / sumARoot : E;
        // Below its target on an estimate that cannot be trusted yet (heavy tails, too few
        // independent groups): one more pass.
        if (!(p.error[t] > target) && p.reliable[t]) continue;
        // Passes the tile still needs if its error keeps falling as 1/n, at most as many as
        // it has (the estimate is noisy) and at least one.
        double more = std::ceil(double(p.merged[t]) * (p.error[t] / target - 1.0));
        uint32_t k = uint32_t(std::clamp(more, 1.0, double(p.merged[t])));
        r.more.push_back({t, std::min(k, left), -std::max(p.error[t] / target, 1.0)});
    }
    return r;
}

}  // namespace tessera::job
