// The concentric disk mapping evaluates its sines and cosines by polynomials on a quarter of
// the circle (core/warp.cpp): its points must be the exact mapping's to float rounding, over
// the whole square, the diagonals and the axes included.
#include <gtest/gtest.h>

#include <cmath>

#include "tessera/render/core/warp.h"

namespace tessera {
namespace {

// Shirley and Chiu's mapping in double precision with the library's sine and cosine.
Point2f exactDisk(double u, double v) {
    const double a = 2 * u - 1, b = 2 * v - 1;
    if (a == 0 && b == 0) return {0, 0};
    const double r = std::abs(a) > std::abs(b) ? a : b;
    const double phi =
        std::abs(a) > std::abs(b) ? M_PI / 4 * (b / a) : M_PI / 2 - M_PI / 4 * (a / b);
    return {float(r * std::cos(phi)), float(r * std::sin(phi))};
}

TEST(WarpDisk, ConcentricMappingIsExactToFloatRounding) {
    const int n = 1024;
    double worst = 0;
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
            const float u = float(i) / n, v = float(j) / n;
            const Point2f p = warp::squareToUniformDisk(Point2f(u, v));
            const Point2f q = exactDisk(u, v);
            worst = std::max({worst, double(std::abs(p.x - q.x)), double(std::abs(p.y - q.y))});
            ASSERT_LE(p.x * p.x + p.y * p.y, 1.0f + 4e-7f) << u << " " << v;
        }
    // A few float roundings of a coordinate in [-1, 1]; an error in a polynomial's term
    // would show orders of magnitude above it.
    EXPECT_LE(worst, 4e-7) << "largest coordinate error";
    std::printf("largest coordinate error %.3g\n", worst);
}

}  // namespace
}  // namespace tessera
