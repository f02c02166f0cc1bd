// Full-image accumulation of weighted tiles, in double precision so that the result does not
// depend on how many tiles or passes were added, up to float rounding of the inputs.
#pragma once

#include <cstdint>
#include <vector>

#include "tessera/image.h"
#include "tessera/weighted_tile.h"

namespace tessera {

class Accumulator {
public:
    Accumulator() = default;
    Accumulator(int width, int height) { reset(width, height); }
    void reset(int width, int height);

    // Adds a tile; its region must lie inside the image.
    void add(const WeightedTile& t);

    int width() const { return w_; }
    int height() const { return h_; }
    // Σ w·L / Σ w per pixel (0 where no weight arrived).
    Image resolve() const;
    uint64_t invalidSamples() const { return invalid_; }
    uint64_t totalSamples() const;
    // Read access for checkpoints and error estimates.
    const std::vector<double>& sums() const { return sum_; }
    const std::vector<uint32_t>& counts() const { return count_; }
    std::vector<double>& sums() { return sum_; }
    std::vector<uint32_t>& counts() { return count_; }
    void setInvalidSamples(uint64_t n) { invalid_ = n; }
    // What was added after `earlier`, an earlier state of this accumulator (e.g. the second
    // half of the passes: the final state since the state after the first half).
    Accumulator since(const Accumulator& earlier) const;
    // Puts back a state saved from sums(), counts() and invalidSamples(); throws when the
    // sizes do not fit the image.
    void restore(std::vector<double> sums, std::vector<uint32_t> counts, uint64_t invalid);

private:
    int w_ = 0, h_ = 0;
    std::vector<double> sum_;      // R, G, B, W per pixel
    std::vector<uint32_t> count_;  // samples per pixel
    uint64_t invalid_ = 0;
};

}  // namespace tessera
