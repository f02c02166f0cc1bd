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
    double sumA = 0, sumARoot = 0, sumAErr = 0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        double a = double(p.tiles[t].area());
        double n = double(p.passes[p.merged[t] - 1].end);
        sumA += a;
        sumAErr += a * p.error[t];
        sumARoot += a * std::sqrt(std::max(p.error[t], 0.0) * n);
    }
    r.imageError = std::isfinite(sumAErr) ? sumAErr / sumA : -1.0;
    for (uint32_t t = 0; t < nTiles; ++t) {
        if (p.scheduled[t] != p.merged[t] || p.scheduled[t] >= nPasses) continue;
        double n = double(p.passes[p.merged[t] - 1].end);
        double target = sumARoot > 0 ? E * std::sqrt(p.error[t] * n) * sumA / sumARoot : E;
        // Below its target on an estimate that cannot be trusted yet (heavy tails, too few
        // independent groups): one more pass.
        if (!(p.error[t] > target) && p.reliable[t]) continue;
        // Passes the tile still needs if its error keeps falling as 1/n, at most as many as
        // it has (the estimate is noisy) and at least one.
        double more = std::ceil(double(p.merged[t]) * (p.error[t] / target - 1.0));
        uint32_t k = uint32_t(std::clamp(more, 1.0, double(p.merged[t])));
        k = std::min(k, nPasses - p.scheduled[t]);
        r.more.push_back({t, k, -std::max(p.error[t] / target, 1.0)});
    }
    return r;
}

}  // namespace tessera::job
