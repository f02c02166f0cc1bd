// Weighted tiles (EXR encoding), the accumulator, tiling and pass cutting (common/).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <iterator>
#include <optional>
#include <random>
#include <string_view>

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

void expectSameTile(const WeightedTile& a, const WeightedTile& b) {
    EXPECT_EQ(a.tile, b.tile);
    EXPECT_EQ(a.region, b.region);
    EXPECT_EQ(a.imageWidth, b.imageWidth);
    EXPECT_EQ(a.imageHeight, b.imageHeight);
    EXPECT_EQ(a.sampleBegin, b.sampleBegin);
    EXPECT_EQ(a.sampleEnd, b.sampleEnd);
    EXPECT_EQ(a.invalidSamples, b.invalidSamples);
    EXPECT_EQ(a.replicate, b.replicate);
    ASSERT_EQ(a.rgbw.size(), b.rgbw.size());
    // Bits, not values: NaN payloads and negative zero too.
    EXPECT_EQ(std::memcmp(a.rgbw.data(), b.rgbw.data(), a.rgbw.size() * sizeof(float)), 0);
    EXPECT_EQ(a.count, b.count);
}

void expectExactRoundTrip(TileCompression c) {
    WeightedTile t = randomTile(Rect{16, 8, 32, 20}, 2, 40, 22, 1);
    expectSameTile(decodeTileExr(encodeTileExr(t, c)), t);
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

// Tiles of several shapes: borders clipped on each side, one pixel, odd sizes, and values
// whose bits must survive (NaN payloads, negative zero, denormals, huge counts).
std::vector<WeightedTile> plainCodecTiles() {
    std::vector<WeightedTile> tiles;
    tiles.push_back(randomTile(Rect{16, 8, 32, 20}, 2, 40, 22, 11));
    tiles.push_back(randomTile(Rect{0, 0, 7, 5}, 3, 9, 6, 12));
    tiles.push_back(randomTile(Rect{4, 4, 5, 5}, 0, 5, 5, 13));
    tiles.push_back(randomTile(Rect{224, 224, 256, 256}, 2, 256, 256, 14));
    WeightedTile odd = randomTile(Rect{3, 1, 40, 2}, 1, 41, 3, 15);
    const uint32_t bits[] = {0x7fc01234u, 0x80000000u, 0x00000001u, 0xff800000u, 0x7f7fffffu};
    for (size_t i = 0; i < std::size(bits); ++i) std::memcpy(&odd.rgbw[i * 3], &bits[i], 4);
    odd.count[0] = 0xffffffffu;
    odd.sampleBegin = 0;
    odd.sampleEnd = uint64_t(1) << 40;
    odd.invalidSamples = 0;
    tiles.push_back(odd);
    for (uint64_t r : {uint64_t(0), uint64_t(1), uint64_t(64)}) {
        WeightedTile t = randomTile(Rect{8, 0, 16, 8}, 2, 16, 16, 16 + uint32_t(r));
        t.replicate = r;
        tiles.push_back(t);
    }
    return tiles;
}

TEST(WeightedTile, UncompressedTilesAreTheBytesOpenExrWrites) {
    for (const WeightedTile& t : plainCodecTiles()) {
        const std::string own = encodeTileExr(t, TileCompression::None);
        EXPECT_EQ(own, tile_exr_detail::encodeWithOpenExr(t, TileCompression::None))
            << "tile " << t.region.x0 << "," << t.region.y0 << " " << t.region.width() << "x"
            << t.region.height() << " replicate " << t.replicate;
        WeightedTile viaOpenExr = tile_exr_detail::decodeWithOpenExr(own);
        ASSERT_TRUE(tile_exr_detail::decodePlain(own));
        WeightedTile own2 = decodeTileExr(own);
        expectSameTile(own2, viaOpenExr);
        expectSameTile(own2, t);
    }
}

// Bytes of `good` changed in turn, every byte up to `denseUntil` and every `stride`-th after,
// each three ways: what the decoder's own reader `own` takes, OpenEXR reads the same (or
// rejects for a display attribute that tiles do not use); what it does not take goes to
// OpenEXR as before. Both outcomes must occur more than 100 times.
void expectDamagedTilesReadAsOpenExrReadsThem(
    const std::string& good, size_t denseUntil, size_t stride,
    std::optional<WeightedTile> (*own)(const std::string&)) {
    ASSERT_TRUE(own(good));
    size_t agreed = 0, declined = 0;
    for (size_t i = 0; i < good.size(); i += i < denseUntil ? 1 : stride)
        for (unsigned char x : {0x01, 0x80, 0xff}) {
            SCOPED_TRACE("byte " + std::to_string(i) + " xor " + std::to_string(x));
            std::string bad = good;
            bad[i] = char(bad[i] ^ x);
            std::optional<WeightedTile> mine;
            try {
                mine = own(bad);
            } catch (const Error&) {
                // A bad tessera.* attribute: OpenEXR's reader must reject it too.
                EXPECT_THROW(tile_exr_detail::decodeWithOpenExr(bad), Error);
                continue;
            }
            if (!mine) {
                ++declined;
                continue;
            }
            const std::string_view at(good.data() + std::max<size_t>(i, 32) - 32, 32);
            const bool displayOnly = at.find("pixelAspectRatio") != std::string_view::npos ||
                                     at.find("screenWindow") != std::string_view::npos;
            try {
                expectSameTile(*mine, tile_exr_detail::decodeWithOpenExr(bad));
                ++agreed;
            } catch (const Error& e) {
                EXPECT_TRUE(displayOnly) << e.what();
            }
        }
    EXPECT_GT(agreed, 100u);
    EXPECT_GT(declined, 100u);
}

TEST(WeightedTile, UncompressedDecodingAgreesWithOpenExrOnDamagedTiles) {
    // The header and offset table byte by byte, then some of the pixels.
    const WeightedTile t = randomTile(Rect{8, 4, 13, 9}, 1, 16, 12, 21);
    const std::string good = encodeTileExr(t, TileCompression::None);
    const size_t pixelsAt = good.find("tessera.tile") + 40 + 8 * size_t(t.region.height());
    ASSERT_LT(pixelsAt, good.size());
    expectDamagedTilesReadAsOpenExrReadsThem(good, pixelsAt + 16, 7, tile_exr_detail::decodePlain);
}

TEST(WeightedTile, ZipTilesAreReadAsOpenExrReadsThem) {
    std::vector<WeightedTile> tiles = plainCodecTiles();
    // Smooth values, which zlib shrinks (a chunk it cannot shrink is stored raw).
    WeightedTile smooth = randomTile(Rect{0, 0, 32, 40}, 0, 32, 40, 30);
    for (size_t i = 0; i < smooth.pixelCount(); ++i)
        for (int c = 0; c < 4; ++c) smooth.rgbw[i * 4 + size_t(c)] = float(i % 7);
    tiles.push_back(smooth);
    for (const WeightedTile& t : tiles) {
        SCOPED_TRACE("tile " + std::to_string(t.region.width()) + "x" +
                     std::to_string(t.region.height()));
        const std::string zip = encodeTileExr(t, TileCompression::Zip);
        const std::optional<WeightedTile> own = tile_exr_detail::decodeZip(zip);
        ASSERT_TRUE(own);
        expectSameTile(*own, tile_exr_detail::decodeWithOpenExr(zip));
        expectSameTile(*own, t);
        expectSameTile(decodeTileExr(zip), t);
        EXPECT_FALSE(tile_exr_detail::decodePlain(zip));
        EXPECT_FALSE(tile_exr_detail::decodeZip(encodeTileExr(t, TileCompression::None)));
    }
    EXPECT_LT(encodeTileExr(smooth, TileCompression::Zip).size(),
              encodeTileExr(smooth, TileCompression::None).size() / 4);
}

TEST(WeightedTile, ZipDecodingAgreesWithOpenExrOnDamagedTiles) {
    // The header, the offset table and the start of the compressed data byte by byte, then
    // every third byte.
    const WeightedTile t = randomTile(Rect{8, 4, 13, 24}, 1, 16, 30, 31);
    expectDamagedTilesReadAsOpenExrReadsThem(encodeTileExr(t, TileCompression::Zip), 400, 3,
                                             tile_exr_detail::decodeZip);
}

TEST(WeightedTile, UncompressedTilesOpenExrCanStillReadAreRead) {
    // A zeroed line offset table: OpenEXR rebuilds it from the chunks; the decoder's own
    // reader leaves such a file to it.
    const WeightedTile t = randomTile(Rect{0, 0, 6, 6}, 1, 8, 8, 22);
    std::string bytes = encodeTileExr(t, TileCompression::None);
    const size_t table = bytes.find("tessera.tile") + 40;
    std::fill(bytes.begin() + ptrdiff_t(table), bytes.begin() + ptrdiff_t(table + 8 * 7), '\0');
    EXPECT_FALSE(tile_exr_detail::decodePlain(bytes));
    expectSameTile(decodeTileExr(bytes), t);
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
