// Exact stratification checks of 2-D point sets for the sampler tests.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tessera {

// How many of the 2^k points (x, y) fall in each cell of the 2^a × 2^(k−a) grid, for every a
// (a (0,k,2)-net in base 2 has exactly one in every cell); returns the first cell count that
// is not 1, or "" when all are.
inline std::string checkNet(const float* x, const float* y, int k) {
    const size_t n = size_t(1) << k;
    for (int a = 0; a <= k; ++a) {
        const uint32_t cx = 1u << a, cy = 1u << (k - a);
        std::vector<int> cells(size_t(cx) * cy, 0);
        for (size_t i = 0; i < n; ++i) {
            uint32_t ix = uint32_t(x[i] * float(cx)), iy = uint32_t(y[i] * float(cy));
            if (ix >= cx || iy >= cy) return "a point outside [0, 1)";
            ++cells[size_t(iy) * cx + ix];
        }
        for (size_t c = 0; c < cells.size(); ++c)
            if (cells[c] != 1)
                return "grid " + std::to_string(cx) + "x" + std::to_string(cy) + ", cell " +
                       std::to_string(c) + " holds " + std::to_string(cells[c]);
    }
    return "";
}

}  // namespace tessera
