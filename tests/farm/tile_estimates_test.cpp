// The per-tile estimate cache and its reliability against the estimator's own whole-image
// scan: tiles that do not divide the image, results with a filter border that reaches into
// the neighbours, and passes merged in an arbitrary order.
#include "tile_estimates.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "tessera/weighted_tile.h"

namespace tessera::coord {
namespace {

constexpr int kW = 40, kH = 24, kTile = 16, kBorder = 2;

// One pass of `tile`: noisy values with a border that splats into the neighbouring tiles.
WeightedTile noisyPass(const Rect& tile, std::mt19937_64& rng) {
    WeightedTile t;
    t.allocate(tile, kBorder, kW, kH);
    std::normal_distribution<float> noise(0.5f, 0.2f);
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        const float w = tile.contains(t.region.x0 + int(i % size_t(t.region.width())),
                                      t.region.y0 + int(i / size_t(t.region.width())))
                            ? 1.0f
                            : 0.25f;
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = w * std::max(0.0f, noise(rng));
        t.rgbw[i * 4 + 3] = w;
        t.count[i] = 1;
    }
    return t;
}

TEST(TileEstimates, EqualTheWholeImageScanAfterEveryMerge) {
    const std::vector<Rect> tiles = makeTiles(kW, kH, kTile);
    ASSERT_EQ(tiles.size(), 6u);  // 3 x 2, the last column and row cut short
    job::JobImage est(kW, kH);
    TileEstimates cache(tiles, kW, kTile);
    std::mt19937_64 rng(7);
    int compared = 0, reliable = 0;
    for (int pass = 0; pass < 8; ++pass) {
        std::vector<size_t> order(tiles.size());
        for (size_t t = 0; t < order.size(); ++t) order[t] = t;
        std::shuffle(order.begin(), order.end(), rng);
        for (size_t t : order) {
            const WeightedTile w = noisyPass(tiles[t], rng);
            est.add(w);
            cache.touched(w.region);
            const double want = est.estimatedRelMSE(), got = cache.image(est);
            EXPECT_EQ(cache.reliability(), est.reliability()) << "pass " << pass << " tile " << t;
            reliable += cache.reliability() == ErrorEstimator::Reliability::Reliable;
            if (std::isnan(want)) {
                EXPECT_TRUE(std::isnan(got)) << "pass " << pass << " tile " << t;
                continue;
            }
            ASSERT_FALSE(std::isnan(got)) << "pass " << pass << " tile " << t;
            EXPECT_NEAR(got, want, 1e-12 * want) << "pass " << pass << " tile " << t;
            ++compared;
        }
    }
    EXPECT_GT(compared, 20);  // most merges had an estimate to compare
    EXPECT_GT(reliable, 6);   // and from 4 passes on, a reliable one
}

// Two replicates of 32 samples (sobol's first 64): the tiles' estimates take neighbour
// denominators and the image's reliability comes from their checkerboard halves; the cache
// says what the whole-image scan says, and both trust it.
TEST(TileEstimates, TwoReplicatesAgreeWithTheWholeImageScan) {
    const std::vector<Rect> tiles = makeTiles(kW, kH, kTile);
    job::JobImage est(kW, kH);
    TileEstimates cache(tiles, kW, kTile);
    std::mt19937_64 rng(11);
    std::normal_distribution<float> noise(0.5f, 0.2f);
    for (uint64_t block = 0; block < 2; ++block)
        for (const Rect& tile : tiles) {
            WeightedTile t;
            t.allocate(tile, 0, kW, kH);
            t.sampleBegin = block * 32;
            t.sampleEnd = t.sampleBegin + 32;
            t.replicate = 32;
            for (size_t i = 0; i < t.pixelCount(); ++i) {
                for (int k = 0; k < 32; ++k)
                    for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] += std::max(0.0f, noise(rng));
                t.rgbw[i * 4 + 3] = 32.0f;
                t.count[i] = 32;
            }
            est.add(t);
            cache.touched(t.region);
        }
    const double want = est.estimatedRelMSE();
    ASSERT_FALSE(std::isnan(want));
    EXPECT_NEAR(cache.image(est), want, 1e-12 * want);
    EXPECT_EQ(est.reliability(), ErrorEstimator::Reliability::Reliable);
    EXPECT_EQ(cache.reliability(), est.reliability());
}

TEST(TileEstimates, RescanOnlyWhatAMergeTouched) {
    const std::vector<Rect> tiles = makeTiles(kW, kH, kTile);
    job::JobImage est(kW, kH);
    TileEstimates cache(tiles, kW, kTile);
    std::mt19937_64 rng(3);
    for (int pass = 0; pass < 4; ++pass)
        for (const Rect& t : tiles) est.add(noisyPass(t, rng));
    const double before = cache.image(est);
    ASSERT_NEAR(before, est.estimatedRelMSE(), 1e-12 * before);
    // A merge the cache is not told of stays unseen: it keeps the tiles it scanned.
    est.add(noisyPass(tiles[0], rng));
    EXPECT_EQ(cache.image(est), before);
    cache.touched(Rect{0, 0, kTile + kBorder, kTile + kBorder});
    EXPECT_NEAR(cache.image(est), est.estimatedRelMSE(), 1e-12 * before);
}

}  // namespace
}  // namespace tessera::coord
