// The zsobol sampler stratifies a pixel's samples as sobol does and, beyond that, the samples
// of neighbouring pixels together: for every pair of dimensions (2j, 2j+1), the samples of
// every aligned 2^j × 2^j quad of pixels in one replicate block are a (0,2)-net (exactly
// one point in every elementary interval), which is what spreads the error as blue noise.
// Exact, so no significance level: one empty cell fails. The sobol sampler, with a
// randomisation per pixel, does not (checked too, so the test can tell them apart). Also:
// coordinates are uniform over seeds (Kolmogorov-Smirnov), distinct pairs of a sample are
// uncorrelated, and a pixel integral is unbiased (a t-test over seeds).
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

std::shared_ptr<Sampler> make(const char* name, int replicate) {
    PropertyList p;
    p.setInteger("sampleCount", 256);
    p.setInteger("replicate", replicate);
    return std::static_pointer_cast<Sampler>(
        ObjectFactory::create(std::string("sampler/") + name, p));
}

// The `count` samples from `index` on of every pixel of the side × side square at (x0, y0),
// dimensions 2·pair and 2·pair + 1, checked as a (0, k, 2)-net for every aligned 2^k of them.
std::string checkSquare(const Sampler& s, uint64_t seed, uint32_t x0, uint32_t y0, uint32_t side,
                        uint64_t index, uint32_t count, uint32_t pair) {
    std::vector<float> x, y;
    for (uint32_t py = y0; py < y0 + side; ++py)
        for (uint32_t px = x0; px < x0 + side; ++px)
            for (uint32_t i = 0; i < count; ++i) {
                SampleId id = makeSampleId(seed, px, py, index + i);
                x.push_back(s.value(id, 2 * pair));
                y.push_back(s.value(id, 2 * pair + 1));
            }
    const int k = int(std::log2(double(x.size())));
    return checkNet(x.data(), y.data(), k);
}

TEST(ZSobolSampler, PixelBlocksAreNets) {
    // A pixel's first 2^k samples of a block, for every k up to the whole block.
    for (int replicate : {16, 32, 256}) {
        auto s = make("zsobol", replicate);
        const int bits = int(std::log2(replicate));
        for (uint64_t seed : {0ull, 9ull})
            for (auto [px, py] : {std::pair{0u, 0u}, {5u, 3u}, {1023u, 77u}, {9000u, 20000u}})
                for (uint32_t pair : {0u, 1u, 4u, 23u})
                    for (uint64_t block : {0ull, 1ull, 5ull})
                        for (int k = 0; k <= bits; ++k) {
                            std::string bad =
                                checkSquare(*s, seed, px, py, 1, block * replicate, 1u << k, pair);
                            ASSERT_EQ(bad, "")
                                << "replicate " << replicate << " pixel (" << px << ", " << py
                                << ") pair " << pair << " block " << block << ": first 2^" << k;
                        }
    }
}

TEST(ZSobolSampler, AlignedQuadsOfPixelsAreNets) {
    for (int replicate : {1, 4, 32}) {
        auto z = make("zsobol", replicate);
        auto sobol = make("sobol", replicate);
        int sobolFailures = 0, squares = 0;
        for (uint64_t seed : {0ull, 3ull})
            for (uint32_t side : {2u, 4u})
                for (auto [x0, y0] : {std::pair{0u, 0u}, {8u, 4u}, {124u, 200u}})
                    for (uint32_t pair : {0u, 2u, 11u})
                        for (uint64_t block : {0ull, 2ull}) {
                            std::string bad = checkSquare(*z, seed, x0, y0, side, block * replicate,
                                                          uint32_t(replicate), pair);
                            ASSERT_EQ(bad, "") << "replicate " << replicate << " " << side << "x"
                                               << side << " pixels at (" << x0 << ", " << y0
                                               << ") pair " << pair << " block " << block;
                            ++squares;
                            if (!checkSquare(*sobol, seed, x0, y0, side, block * replicate,
                                             uint32_t(replicate), pair)
                                     .empty())
                                ++sobolFailures;
                        }
        // Independent scrambles per pixel rarely make a net together.
        EXPECT_GT(sobolFailures, squares / 2) << "replicate " << replicate;
    }
}

TEST(ZSobolSampler, CoordinatesAreUniformOverSeeds) {
    // One sample of one pixel under 4000 seeds: every seed is its own randomisation, so these
    // are independent. Critical value of the KS test at alpha = 1e-4.
    auto s = make("zsobol", 32);
    const int n = 4000;
    const double crit = std::sqrt(-std::log(1e-4 / 2) / (2.0 * n));
    for (uint32_t dim : {0u, 1u, 4u, 9u, 33u})
        for (uint64_t index : {0ull, 17ull}) {
            std::vector<double> u;
            for (int seed = 0; seed < n; ++seed)
                u.push_back(s->value(makeSampleId(uint64_t(seed), 6, 2, index), dim));
            EXPECT_LT(stats::ksStatistic(u), crit) << "dimension " << dim << " sample " << index;
        }
}

TEST(ZSobolSampler, PairsOfOneSampleAreUncorrelated) {
    // Dimension 0 against 2 and 1 against 3 over the 256 samples of 400 pixels (8 replicate
    // blocks each): standard error about 1/sqrt(400 * 256) per mean; 5 of them.
    auto s = make("zsobol", 32);
    const int pixels = 400, n = 256;
    for (auto [a, b] : {std::pair{0u, 2u}, {1u, 3u}, {2u, 7u}}) {
        double sum = 0;
        for (int p = 0; p < pixels; ++p)
            for (int i = 0; i < n; ++i) {
                SampleId id = makeSampleId(5, uint32_t(p % 20), uint32_t(p / 20), uint64_t(i));
                sum += (s->value(id, a) - 0.5) * (s->value(id, b) - 0.5) * 12.0;
            }
        EXPECT_LT(std::abs(sum / (pixels * n)), 5.0 / std::sqrt(double(pixels) * n))
            << "dimensions " << a << ", " << b;
    }
}

TEST(ZSobolSampler, PairsAreUncorrelatedAcrossTheTile) {
    // One sample of each of 400 neighbouring pixels, all of one randomisation: a pair's
    // permutation of the pixels' shared place in the sequence is all that keeps its strata
    // from moving with another pair's over the whole tile. The mean of
    // 12 (u_a − 1/2)(u_b − 1/2) over the pixels has a standard deviation of 1/20 where the
    // pixels are independent (sobol's are); its root mean square over 64 seeds must stay
    // within 1.5 times that (a correlation shared by the tile gives twice it and more).
    const int pixels = 400, seeds = 64;
    for (int replicate : {1, 2, 4, 8, 32})
        for (uint64_t index : {0ull, 5ull})
            for (auto [a, b] : {std::pair{0u, 2u}, {1u, 3u}, {0u, 6u}}) {
                auto s = make("zsobol", replicate);
                double squares = 0;
                for (uint64_t seed = 0; seed < seeds; ++seed) {
                    double sum = 0;
                    for (int p = 0; p < pixels; ++p) {
                        SampleId id = makeSampleId(seed, uint32_t(p % 20), uint32_t(p / 20), index);
                        sum += (s->value(id, a) - 0.5) * (s->value(id, b) - 0.5) * 12.0;
                    }
                    squares += (sum / pixels) * (sum / pixels);
                }
                EXPECT_LT(std::sqrt(squares / seeds), 1.5 / std::sqrt(double(pixels)))
                    << "replicate " << replicate << " sample " << index << " dimensions " << a
                    << ", " << b;
            }
}

TEST(ZSobolSampler, PixelIntegralIsUnbiased) {
    // The integral of a discontinuous function over a dimension pair, 32 samples of one pixel
    // (one block) per seed, 2000 seeds: a two-sided t-test at alpha = 1e-4 of the seeds'
    // estimates against the exact value. Exact: the disk x² + y² < 1/2 covers π/8 of the
    // square, and f = disk + x·y integrates to π/8 + 1/4.
    auto s = make("zsobol", 32);
    const double exact = M_PI / 8 + 0.25;
    for (uint32_t pair : {0u, 3u}) {
        std::vector<double> est;
        for (int seed = 0; seed < 2000; ++seed) {
            double sum = 0;
            for (int i = 0; i < 32; ++i) {
                SampleId id = makeSampleId(uint64_t(seed), 13, 40, uint64_t(i));
                const double x = s->value(id, 2 * pair), y = s->value(id, 2 * pair + 1);
                sum += (x * x + y * y < 0.5 ? 1.0 : 0.0) + x * y;
            }
            est.push_back(sum / 32);
        }
        const stats::MeanEstimate m = stats::meanOf(est);
        EXPECT_LT(std::abs(m.mean - exact),
                  stats::tThreshold(1e-4, double(est.size() - 1)) * m.stdError)
            << "pair " << pair;
    }
}

TEST(ZSobolSampler, RejectsBadReplicates) {
    for (int r : {0, 3, 1 << 17, -4}) {
        PropertyList p;
        p.setInteger("replicate", r);
        EXPECT_THROW(ObjectFactory::create("sampler/zsobol", p), SceneError) << r;
    }
    EXPECT_EQ(make("zsobol", 64)->replicate(), 64u);
}

}  // namespace
}  // namespace tessera
