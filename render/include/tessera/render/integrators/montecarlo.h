// State every Monte Carlo path integrator shares (Mitsuba's MonteCarloIntegrator): the
// longest path and the depth from which Russian roulette may end paths.
#pragma once

#include <algorithm>

#include "tessera/render/integrators/integrator.h"
#include "tessera/render/scene/proplist.h"

namespace tessera {

class MonteCarloIntegrator : public Integrator {
public:
    // Longest path in segments, camera segment included (1 = emitters seen directly,
    // 2 = direct lighting, ...); -1 = unlimited.
    int maxDepth() const { return maxDepth_; }
    // Bounces (vertices after the camera's) before Russian roulette starts.
    int rrDepth() const { return rrDepth_; }

protected:
    // Reads the optional `maxDepth` and `rrDepth` properties.
    explicit MonteCarloIntegrator(const PropertyList& p) {
        maxDepth_ = p.getInteger("maxDepth", -1);
        if (maxDepth_ < -1 || maxDepth_ == 0)
            p.fail("maxDepth", "must be -1 (unlimited) or a positive number of segments");
        rrDepth_ = p.getInteger("rrDepth", 4);
        if (rrDepth_ < 0) p.fail("rrDepth", "must be zero or positive");
    }
    // Fixed depths, no properties (the direct-lighting integrators).
    MonteCarloIntegrator(int maxDepth, int rrDepth) : maxDepth_(maxDepth), rrDepth_(rrDepth) {}

    int maxDepth_ = -1;
    int rrDepth_ = 4;
};

// Russian roulette (Nori): from `rrDepth` bounces on, continue with probability
// min(max(throughput) * eta^2, 0.99), where eta is the product of the relative IORs crossed,
// so that the 1/eta^2 radiance scaling of refraction does not end paths inside glass early.
// `bounces` counts the vertices after the camera's so far (0 at the first hit). Returns false
// when the path ends; otherwise divides the throughput by the probability.
inline bool russianRoulette(float u, int bounces, int rrDepth, Color3f& throughput, float eta) {
    if (bounces < rrDepth) return true;
    float q = std::min(throughput.maxCoeff() * eta * eta, 0.99f);
    if (!(q > 0)) return false;
    if (u >= q) return false;
    throughput = throughput / q;
    return true;
}

}  // namespace tessera
