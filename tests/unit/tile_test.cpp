// Weighted tiles (EXR encoding), the accumulator, tiling and pass cutting (common/).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "tessera/accumulator.h"
#include "tessera/error.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

namespace tessera {
namespace {

WeightedTile randomTile(const Rect& r, int border, int w, int h, uint32_t seed) {
    WeightedTile t;
    t.allocate(r, border, w, h);
    t.sampleBegin = 8;
    t.sampleEnd = 24;
    t.invalidSamples = 3;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 10.0f);
    for (float& v : t.rgbw) v = u(rng);
    for (uint32_t& c : t.count) c = rng() % 100;
    return t;
}

TEST(WeightedTile, AllocateClipsTheBorderToTheImage) {
    WeightedTile t;
    t.allocate(Rect{0, 0, 8, 8}, 2, 20, 10);
    EXPECT_EQ(t.region, (Rect{0, 0, 10, 10}));
    EXPECT_EQ(t.rgbw.size(), 100u * 4);
    EXPECT_EQ(t.count.size(), 100u);
    t.allocate(Rect{8, 2, 16, 6}, 1, 20, 10);
    EXPECT_EQ(t.region, (Rect{7, 1, 17, 7}));
    for (float v : t.rgbw) EXPECT_EQ(v, 0.0f);
}

void expectExactRoundTrip(TileCompression c) {
    WeightedTile t = randomTile(Rect{16, 8, 32, 20}, 2, 40, 22, 1);
    std::string bytes = encodeTileExr(t, c);
    WeightedTile d = decodeTileExr(bytes);
    EXPECT_EQ(d.tile, t.tile);
    EXPECT_EQ(d.region, t.region);
    EXPECT_EQ(d.imageWidth, t.imageWidth);
    EXPECT_EQ(d.imageHeight, t.imageHeight);
    EXPECT_EQ(d.sampleBegin, t.sampleBegin);
    EXPECT_EQ(d.sampleEnd, t.sampleEnd);
    EXPECT_EQ(d.invalidSamples, t.invalidSamples);
    EXPECT_EQ(d.rgbw, t.rgbw);
    EXPECT_EQ(d.count, t.count);
}

TEST(WeightedTile, ExrRoundTripIsExact) { expectExactRoundTrip(TileCompression::Zip); }
TEST(WeightedTile, ExrRoundTripIsExactUncompressed) { expectExactRoundTrip(TileCompression::None); }

TEST(WeightedTile, CompressesUnlessTheUnitWasFast) {
    // A 36² tile (32² and its border): ZIP costs it about 0.7 ms.
    EXPECT_EQ(tileCompressionFor(0.005, 36 * 36), TileCompression::None);
    EXPECT_EQ(tileCompressionFor(3.0, 36 * 36), TileCompression::Zip);
    EXPECT_EQ(tileCompressionFor(0.005, 4), TileCompression::Zip);
    // What the choice changes: a smooth tile shrinks under ZIP, and stays whole without.
    WeightedTile t;
    t.allocate(Rect{0, 0, 32, 32}, 2, 64, 64);
    std::fill(t.rgbw.begin(), t.rgbw.end(), 0.5f);
    const size_t raw = t.rgbw.size() * sizeof(float) + t.count.size() * sizeof(uint32_t);
    EXPECT_LT(encodeTileExr(t, TileCompression::Zip).size(), raw / 4);
    EXPECT_GT(encodeTileExr(t, TileCompression::None).size(), raw);
}

TEST(WeightedTile, ExrRoundTripOfAOnePixelTile) {
    WeightedTile t = randomTile(Rect{4, 4, 5, 5}, 0, 5, 5, 2);
    WeightedTile d = decodeTileExr(encodeTileExr(t));
    EXPECT_EQ(d.region, (Rect{4, 4, 5, 5}));
    EXPECT_EQ(d.rgbw, t.rgbw);
}

TEST(WeightedTile, DecodeRejectsGarbage) {
    EXPECT_THROW(decodeTileExr(""), Error);
    EXPECT_THROW(decodeTileExr("this is not an EXR file at all"), Error);
    std::string bytes = encodeTileExr(randomTile(Rect{0, 0, 8, 8}, 1, 16, 16, 3));
    EXPECT_THROW(decodeTileExr(bytes.substr(0, bytes.size() / 2)), Error);
}

TEST(Accumulator, AddsTilesAndDividesOnce) {
    Accumulator acc(4, 1);
    WeightedTile a, b;
    a.allocate(Rect{0, 0, 2, 1}, 1, 4, 1);  // region x 0..3
    b.allocate(Rect{2, 0, 4, 1}, 1, 4, 1);  // region x 1..4
    // Pixel 1 gets weight from both tiles: (2*1 + 1*4) / (2 + 1) = 2 in red.
    a.rgbw[a.index(1, 0) * 4 + 0] = 2.0f;
    a.rgbw[a.index(1, 0) * 4 + 3] = 2.0f;
    b.rgbw[b.index(1, 0) * 4 + 0] = 4.0f;
    b.rgbw[b.index(1, 0) * 4 + 3] = 1.0f;
    a.count[a.index(1, 0)] = 5;
    a.invalidSamples = 2;
    b.invalidSamples = 1;
    acc.add(a);
    acc.add(b);
    Image img = acc.resolve();
    EXPECT_FLOAT_EQ(img.at(1, 0)[0], 2.0f);
    EXPECT_FLOAT_EQ(img.at(1, 0)[1], 0.0f);
    // No weight: black, not NaN.
    EXPECT_EQ(img.at(3, 0)[0], 0.0f);
    EXPECT_EQ(acc.invalidSamples(), 3u);
    EXPECT_EQ(acc.totalSamples(), 5u);
}

TEST(Accumulator, RejectsForeignTiles) {
    Accumulator acc(8, 8);
    WeightedTile t;
    t.allocate(Rect{0, 0, 4, 4}, 0, 16, 16);
    EXPECT_THROW(acc.add(t), Error);
}

TEST(Accumulator, OrderOfAdditionDoesNotMatter) {
    Accumulator a(24, 16), b(24, 16);
    std::vector<WeightedTile> tiles;
    uint32_t seed = 10;
    for (const Rect& r : makeTiles(24, 16, 8)) tiles.push_back(randomTile(r, 2, 24, 16, seed++));
    for (auto& t : tiles) a.add(t);
    for (auto it = tiles.rbegin(); it != tiles.rend(); ++it) b.add(*it);
    Image ia = a.resolve(), ib = b.resolve();
    for (size_t i = 0; i < ia.rgb.size(); ++i) EXPECT_NEAR(ia.rgb[i], ib.rgb[i], 1e-6f * ia.rgb[i]);
}

TEST(Accumulator, SinceIsWhatTheLaterTilesAdded) {
    Accumulator all(16, 16), later(16, 16);
    std::vector<WeightedTile> tiles;
    uint32_t seed = 40;
    for (const Rect& r : makeTiles(16, 16, 8)) tiles.push_back(randomTile(r, 1, 16, 16, seed++));
    for (size_t i = 0; i < 2; ++i) all.add(tiles[i]);
    Accumulator firstHalf = all;
    for (size_t i = 2; i < tiles.size(); ++i) all.add(tiles[i]), later.add(tiles[i]);
    Accumulator d = all.since(firstHalf);
    ASSERT_EQ(d.counts(), later.counts());
    EXPECT_EQ(d.invalidSamples(), later.invalidSamples());
    for (size_t i = 0; i < d.sums().size(); ++i)
        EXPECT_NEAR(d.sums()[i], later.sums()[i], 1e-5 * (1 + std::abs(later.sums()[i])));
    EXPECT_THROW(all.since(Accumulator(8, 8)), Error);
}

TEST(Accumulator, RestoreChecksSizes) {
    Accumulator a(4, 2), b(4, 2);
    a.add(randomTile(Rect{0, 0, 4, 2}, 0, 4, 2, 3));
    b.restore(a.sums(), a.counts(), a.invalidSamples());
    EXPECT_EQ(b.sums(), a.sums());
    EXPECT_EQ(b.counts(), a.counts());
    EXPECT_THROW(b.restore(std::vector<double>(3), a.counts(), 0), Error);
    EXPECT_THROW(b.restore(a.sums(), std::vector<uint32_t>(9), 0), Error);
}

TEST(Tiling, TilesCoverTheImageOnce) {
    auto tiles = makeTiles(70, 33, 16);
    EXPECT_EQ(tiles.size(), 5u * 3u);
    std::vector<int> cover(70 * 33, 0);
    for (const Rect& r : tiles) {
        EXPECT_LE(r.width(), 16);
        EXPECT_LE(r.height(), 16);
        for (int y = r.y0; y < r.y1; ++y)
            for (int x = r.x0; x < r.x1; ++x) cover[y * 70 + x]++;
    }
    for (int c : cover) ASSERT_EQ(c, 1);
}

TEST(Tiling, PassesCoverTheSamplesOnce) {
    auto passes = makePasses(100, 30);
    ASSERT_EQ(passes.size(), 4u);
    uint64_t next = 0;
    for (auto& p : passes) {
        EXPECT_EQ(p.begin, next);
        EXPECT_GT(p.count(), 0u);
        next = p.end;
    }
    EXPECT_EQ(next, 100u);
    auto dflt = makePasses(64, 0);
    EXPECT_EQ(dflt.back().end, 64u);
    EXPECT_GE(dflt.size(), 4u);
    EXPECT_LE(dflt.size(), 16u);
    EXPECT_EQ(makePasses(1, 0).size(), 1u);
}

}  // namespace
}  // namespace tessera
