// The sobol sampler's 2-D projections stratify as a base-2 (0,2)-sequence should: for every
// pair of dimensions (2j, 2j+1), the first 2^k samples of a pixel (and every later aligned
// block of 2^k inside one replicate) put exactly one point in every elementary interval of
// area 2^-k, i.e. in every cell of each of the k+1 grids 2^a × 2^(k−a). Exact, so no
// significance level: one empty cell fails. Also: every coordinate is uniform (a
// Kolmogorov-Smirnov test over many pixels, where the scrambles differ), and distinct
// dimension pairs of one pixel are uncorrelated (their index shuffles differ).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "nets.h"
#include "stats.h"
#include "tessera/render/samplers/sampler.h"

namespace tessera {
namespace {

std::shared_ptr<Sampler> makeSobol(int replicate) {
    PropertyList p;
    p.setInteger("sampleCount", 256);
    p.setInteger("replicate", replicate);
    return std::static_pointer_cast<Sampler>(ObjectFactory::create("sampler/sobol", p));
}

TEST(SobolSampler, PairsAreZeroTwoSequences) {
    for (int replicate : {0, 32, 256}) {
        auto s = makeSobol(replicate);
        const int maxK = replicate == 0 ? 10 : int(std::log2(replicate));
        for (uint64_t seed : {0ull, 7ull, 123456789ull})
            for (auto [px, py] : {std::pair{0u, 0u}, {5u, 3u}, {1023u, 77u}})
                for (uint32_t pair : {0u, 1u, 2u, 5u, 17u, 60u}) {
                    // Blocks of 2^k inside the first replicate and, when there is one, the
                    // second replicate's first 2^k.
                    for (uint64_t base : {uint64_t(0), uint64_t(replicate)}) {
                        if (replicate == 0 && base > 0) continue;
                        const size_t n = size_t(1) << maxK;
                        std::vector<float> x(n), y(n);
                        for (size_t i = 0; i < n; ++i) {
                            SampleId id = makeSampleId(seed, px, py, base + i);
                            x[i] = s->value(id, 2 * pair);
                            y[i] = s->value(id, 2 * pair + 1);
                        }
                        for (int k = 0; k <= maxK; ++k)
                            for (size_t off = 0; off + (size_t(1) << k) <= n;
                                 off += size_t(1) << k) {
                                std::string bad = checkNet(x.data() + off, y.data() + off, k);
                                ASSERT_EQ(bad, "")
                                    << "replicate " << replicate << " seed " << seed << " pixel ("
                                    << px << ", " << py << ") dimensions " << 2 * pair << ", "
                                    << 2 * pair + 1 << ": samples " << base + off << " + 2^" << k;
                            }
                    }
                }
    }
}

TEST(SobolSampler, CoordinatesAreUniformAcrossPixels) {
    // Sample 3 of 4000 pixels in a few dimensions: every pixel has its own scramble, so these
    // are independent uniform numbers. Critical value of the KS test at alpha = 1e-4:
    // sqrt(-ln(alpha / 2) / (2 n)) (the fixed seed makes the test deterministic).
    auto s = makeSobol(32);
    const int n = 4000;
    const double crit = std::sqrt(-std::log(1e-4 / 2) / (2.0 * n));
    for (uint32_t dim : {0u, 1u, 4u, 9u, 33u}) {
        std::vector<double> u;
        for (int p = 0; p < n; ++p) u.push_back(s->value(makeSampleId(11, uint32_t(p), 2, 3), dim));
        EXPECT_LT(stats::ksStatistic(u), crit) << "dimension " << dim;
    }
}

TEST(SobolSampler, PairsOfOnePixelAreUncorrelated) {
    // Without a shuffle per pair, dimension 0 and dimension 2 of the same sample would come
    // from the same index and be strongly dependent. The correlation of 256 samples of one
    // pixel, averaged over 400 pixels, has standard error about 1/sqrt(400 * 256); 5 of them.
    auto s = makeSobol(256);
    double sum = 0;
    const int pixels = 400, n = 256;
    for (int p = 0; p < pixels; ++p) {
        double sxy = 0;
        for (int i = 0; i < n; ++i) {
            SampleId id = makeSampleId(5, uint32_t(p), 0, uint64_t(i));
            sxy += (s->value(id, 0) - 0.5) * (s->value(id, 2) - 0.5);
        }
        sum += sxy / n * 12.0;  // correlation: the variance of U(0, 1) is 1/12
    }
    EXPECT_LT(std::abs(sum / pixels), 5.0 / std::sqrt(double(pixels) * n));
}

}  // namespace
}  // namespace tessera
