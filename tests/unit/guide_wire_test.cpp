// path_guided on a farm: guides and unit statistics as bytes (guiding/guide_wire.h), their
// checks, the parameters the coordinator shares with the integrator (guiding/guide_config.h),
// and the proof of the design: training unit by unit, each unit bound to a frozen guide with
// statistics of its own that a coordinator adds and learns from, gives the local image bit
// for bit.
#include "tessera/render/guiding/guide_wire.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <thread>

#include "caustic_box.h"
#include "tessera/error.h"
#include "tessera/render/guiding/guide_config.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/render.h"
#include "tessera/render/render/training.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
// Named, not anonymous: the unity build puts this file beside the other unit tests.
namespace guide_wire_test {

using u128 = unsigned __int128;

Vector3f uniformDirection(std::mt19937& rng) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    return squareToDirection(Point2f(u(rng), u(rng)));
}

// One record of a path at p: radiance from a bright lobe around `peak` over a dim floor,
// drawn uniformly; and what it teaches the BSDF fraction where the guide has a distribution.
struct Rec {
    Point3f p;
    Vector3f d;
    float value;
    float guidePdf;
};

std::vector<Rec> records(const Guide& g, int n, uint32_t seed, Point3f lo, Point3f hi) {
    const Vector3f peak = normalize(Vector3f(0.3f, -0.5f, 0.8f));
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<Rec> out;
    for (int i = 0; i < n; ++i) {
        Point3f p(lo.x + (hi.x - lo.x) * u(rng), lo.y + (hi.y - lo.y) * u(rng),
                  lo.z + (hi.z - lo.z) * u(rng));
        Vector3f d = uniformDirection(rng);
        // Values over many magnitudes, so that an order of additions would show in floats.
        float v = (0.05f + (dot(d, peak) > 0.9f ? 50.0f : 0.0f)) * std::exp(8 * u(rng) - 4);
        const uint32_t leaf = g.leafOf(p);
        out.push_back({p, d, v / kInvFourPi, g.hasEnergy(leaf) ? g.pdf(leaf, d) : -1.0f});
    }
    return out;
}

void recordInto(GuideStats& s, const Rec& r) {
    s.record(r.p, r.d, r.value);
    if (r.guidePdf >= 0)
        s.recordFraction(r.p, r.value * r.value * kInvFourPi, kInvFourPi, r.guidePdf);
}

// A guide learnt over `iterations` iterations from the first, of `n` records each over the
// box [1, 3] x [-1, 0] x [0, 2] (so the cube is the records', not the unit cube).
Guide trained(int iterations, int n, const GuideParams& params) {
    Guide g = Guide::first();
    for (int k = 0; k < iterations; ++k) {
        auto s = GuideStats::next(g, params);
        for (const Rec& r : records(g, n, uint32_t(k + 1), Point3f(1, -1, 0), Point3f(3, 0, 2)))
            recordInto(*s, r);
        g = learn(*s, double(1 << k), params);
    }
    return g;
}

GuideParams splitting() {
    GuideParams p;
    p.spatialThreshold = 2000;
    return p;
}

template <typename T>
bool sameBits(const std::vector<T>& a, const std::vector<T>& b) {
    return a.size() == b.size() &&
           (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Two guides are the same: layout, values and what sampling gives, to the bit.
void expectSameGuide(const Guide& a, const Guide& b) {
    const SDLayout &la = a.layout(), &lb = b.layout();
    EXPECT_EQ(std::memcmp(&la.origin, &lb.origin, sizeof la.origin), 0);
    EXPECT_EQ(std::memcmp(&la.size, &lb.size, sizeof la.size), 0);
    ASSERT_EQ(la.space.size(), lb.space.size());
    for (size_t i = 0; i < la.space.size(); ++i) {
        EXPECT_EQ(la.space[i].child[0], lb.space[i].child[0]) << i;
        EXPECT_EQ(la.space[i].child[1], lb.space[i].child[1]) << i;
        EXPECT_EQ(la.space[i].leaf, lb.space[i].leaf) << i;
        EXPECT_EQ(la.space[i].axis, lb.space[i].axis) << i;
    }
    EXPECT_EQ(la.leafRoot, lb.leafRoot);
    EXPECT_EQ(la.quad, lb.quad);
    EXPECT_TRUE(sameBits(a.energies(), b.energies()));
    EXPECT_TRUE(sameBits(a.totals(), b.totals()));
    EXPECT_TRUE(sameBits(a.fractions(), b.fractions()));
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.0f, 4.0f);
    for (int i = 0; i < 20000; ++i) {
        Point3f p(u(rng), u(rng), u(rng));
        const uint32_t leaf = a.leafOf(p);
        ASSERT_EQ(leaf, b.leafOf(p));
        ASSERT_EQ(a.hasEnergy(leaf), b.hasEnergy(leaf));
        ASSERT_EQ(a.bsdfFraction(leaf, 0.5f), b.bsdfFraction(leaf, 0.5f));
        Vector3f d = uniformDirection(rng);
        ASSERT_EQ(a.pdf(leaf, d), b.pdf(leaf, d)) << i;
        if (!a.hasEnergy(leaf)) continue;
        Point2f s(std::fmod(std::abs(p.x), 1.0f), std::fmod(std::abs(p.y), 1.0f));
        float pa = 0, pb = 0;
        Vector3f da = a.sample(leaf, s, pa), db = b.sample(leaf, s, pb);
        ASSERT_EQ(std::memcmp(&da, &db, sizeof da), 0) << i;
        ASSERT_EQ(pa, pb) << i;
    }
}

TEST(GuideWire, SavedGuideLoadsBitForBit) {
    const Guide g = trained(4, 60000, splitting());
    ASSERT_GT(g.spatialLeaves(), 4u);  // the records split the tree
    ASSERT_GT(g.directionalNodes(), 50u);
    size_t learnt = 0;
    for (float f : g.fractions()) learnt += f > 0;
    ASSERT_GT(learnt, 0u);  // some leaves learnt a fraction
    const std::string bytes = saveGuide(g);
    const Guide back = loadGuide(bytes);
    expectSameGuide(g, back);
    EXPECT_EQ(saveGuide(back), bytes);
    std::cout << g.spatialLeaves() << " leaves, " << g.directionalNodes()
              << " directional nodes: " << g.bytes() << " bytes in memory, " << bytes.size()
              << " saved\n";
}

TEST(GuideWire, FirstGuideLoadsBitForBit) {
    const Guide g = Guide::first();
    EXPECT_FALSE(g.layout().hasCube());
    const Guide back = loadGuide(saveGuide(g));
    expectSameGuide(g, back);
    EXPECT_EQ(back.leafOf(Point3f(5, -7, 1e30f)), 0u);
}

// A small guide (a few leaves and nodes) whose every byte the next tests change.
std::string smallGuide() {
    GuideParams p;
    p.spatialThreshold = 300;
    p.directionalThreshold = 0.2;
    Guide g = trained(2, 1500, p);
    EXPECT_GT(g.spatialLeaves(), 1u);
    return saveGuide(g);
}

TEST(GuideWire, LoadRefusesEveryTruncation) {
    const std::string bytes = smallGuide();
    for (size_t n = 0; n < bytes.size(); ++n)
        EXPECT_THROW(loadGuide(std::string_view(bytes).substr(0, n)), Error) << n;
    EXPECT_THROW(loadGuide(bytes + '\0'), Error);
}

// Uses a guide as the integrator would: leaves, densities, samples, and statistics for it.
void exercise(const Guide& g) {
    std::mt19937 rng(2);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < 64; ++i) {
        const uint32_t leaf = g.leafOf(Point3f(4 * u(rng), u(rng) - 1, 2 * u(rng)));
        ASSERT_LT(leaf, g.spatialLeaves());
        (void)g.pdf(leaf, uniformDirection(rng));
        float pdf = 0;
        if (g.hasEnergy(leaf)) (void)g.sample(leaf, Point2f(u(rng), u(rng)), pdf);
    }
    GuideParams p;
    p.maxBytes = 1 << 20;
    (void)GuideStats::next(g, p);
}

// Every byte changed in three ways: the guide either still loads (and works) or is refused
// with an Error, never a crash. Most changes are refused.
TEST(GuideWire, LoadRefusesOrSurvivesEveryFlippedByte) {
    const std::string bytes = smallGuide();
    size_t refused = 0, tried = 0;
    for (size_t i = 0; i < bytes.size(); ++i)
        for (uint8_t flip : {uint8_t(0x01), uint8_t(0x40), uint8_t(0xff)}) {
            std::string b = bytes;
            b[i] = char(uint8_t(b[i]) ^ flip);
            ++tried;
            try {
                exercise(loadGuide(b));
            } catch (const Error&) {
                ++refused;
            }
        }
    std::cout << refused << " of " << tried << " changed guides refused\n";
    EXPECT_GT(refused, tried / 4);
}

// Guide::first() by hand: "TSGD", version, origin, edge, counts 1 1 1, its spatial node, its
// root, its directional node, its energies, total and fraction.
std::string firstGuideBytes(float edge, uint8_t quadChild, float energy, float fraction) {
    std::string b = "TSGD\x01";
    auto f32 = [&](float f) {
        char c[4];
        std::memcpy(c, &f, 4);
        b.append(c, 4);
    };
    f32(0), f32(0), f32(0), f32(edge);
    b += std::string("\x01\x01\x01", 3);
    b += std::string("\x00\x00\x00\x00", 4);  // children, leaf, axis
    b += '\0';                                // root
    b += char(quadChild), b += std::string(3, '\0');
    for (int q = 0; q < 4; ++q) f32(energy);
    f32(4 * energy), f32(fraction);
    return b;
}

TEST(GuideWire, LoadReadsAGuideWrittenByHand) {
    EXPECT_EQ(firstGuideBytes(0, 0, 0, 0), saveGuide(Guide::first()));
    EXPECT_TRUE(loadGuide(firstGuideBytes(2, 0, 1, 0.3f)).hasEnergy(0));
}
TEST(GuideWire, LoadRefusesAnotherMagic) {
    EXPECT_THROW(loadGuide("TSGX" + firstGuideBytes(0, 0, 0, 0).substr(4)), Error);
}
TEST(GuideWire, LoadRefusesAnotherVersion) {
    std::string b = firstGuideBytes(0, 0, 0, 0);
    b[4] = 2;
    EXPECT_THROW(loadGuide(b), Error);
}
TEST(GuideWire, LoadRefusesANegativeEdge) {
    EXPECT_THROW(loadGuide(firstGuideBytes(-1, 0, 0, 0)), Error);
}
TEST(GuideWire, LoadRefusesANegativeEnergy) {
    EXPECT_THROW(loadGuide(firstGuideBytes(1, 0, -1, 0)), Error);
}
TEST(GuideWire, LoadRefusesANanEnergy) {
    EXPECT_THROW(loadGuide(firstGuideBytes(1, 0, NAN, 0)), Error);
}
TEST(GuideWire, LoadRefusesAnInfiniteEnergy) {
    EXPECT_THROW(loadGuide(firstGuideBytes(1, 0, INFINITY, 0)), Error);
}
TEST(GuideWire, LoadRefusesAnotherFraction) {
    EXPECT_THROW(loadGuide(firstGuideBytes(1, 0, 1, 0.2f)), Error);
}
TEST(GuideWire, LoadRefusesAChildOutOfRange) {
    EXPECT_THROW(loadGuide(firstGuideBytes(1, 1, 1, 0)), Error);
}
TEST(GuideWire, LoadRefusesCountsTheBytesCannotHold) {
    std::string b = firstGuideBytes(0, 0, 0, 0);
    b[21] = '\xff', b.insert(22, "\xff\xff\xff\x0f");  // 2^35 - 1 spatial nodes
    EXPECT_THROW(loadGuide(b), Error);
}

// ---- Statistics

// A unit's statistics written by hand, as guide_wire.h lays them out: indices are given
// whole and written as distances (so that equal or falling ones can be written too).
struct RawStats {
    struct Leaf {
        uint64_t index, records, fractionRecords;
        std::vector<std::pair<int, u128>> moments;
    };
    struct Cell {
        uint64_t index;
        u128 value;
    };
    uint64_t digest = 0, cells = 0, leaves = 0, iteration = 2, samples = 1000;
    bool hasBounds = true;
    float lo[3] = {1, -1, 0}, hi[3] = {3, 0, 2};
    std::vector<Leaf> leafEntries;
    std::vector<Cell> cellEntries;

    std::string bytes() const {
        std::string b = "TSGS";
        auto varint = [&](u128 v) {
            for (; v >= 0x80; v >>= 7) b += char(uint8_t(v) | 0x80);
            b += char(uint8_t(v));
        };
        auto f32 = [&](float f) {
            char c[4];
            std::memcpy(c, &f, 4);
            b.append(c, 4);
        };
        varint(1);
        for (int i = 0; i < 8; ++i) b += char(uint8_t(digest >> (8 * i)));
        varint(cells), varint(leaves), varint(iteration), varint(samples);
        b += char(hasBounds);
        if (hasBounds)
            for (float v : {lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]}) f32(v);
        varint(leafEntries.size());
        for (size_t i = 0; i < leafEntries.size(); ++i) {
            const Leaf& l = leafEntries[i];
            varint(i ? l.index - leafEntries[i - 1].index : l.index);
            varint(l.records), varint(l.fractionRecords);
            uint8_t mask = 0;
            for (auto [k, v] : l.moments) mask |= uint8_t(1 << k);
            b += char(mask);
            for (auto [k, v] : l.moments) varint(v);
        }
        varint(cellEntries.size());
        for (size_t i = 0; i < cellEntries.size(); ++i)
            varint(i ? uint64_t(cellEntries[i].index - cellEntries[i - 1].index)
                     : cellEntries[i].index),
                varint(cellEntries[i].value);
        return b;
    }
};

class AddStats : public ::testing::Test {
protected:
    void SetUp() override {
        guide = std::make_unique<Guide>(trained(2, 20000, splitting()));
        ASSERT_GT(guide->spatialLeaves(), 3u);
        into = GuideStats::next(*guide, params);
        const SDLayout& L = into->layout();
        // A valid unit: two leaves with records, moments and a cell each.
        good.digest = into->layoutDigest();
        good.cells = L.quad.size() * 4;
        good.leaves = L.leafRoot.size();
        good.leafEntries = {{0, 10, 5, {{0, u128(1) << 40}, {5, 3}}}, {2, 20, 0, {}}};
        good.cellEntries = {{L.leafRoot[0] * 4 + 1, u128(1) << 80}, {L.leafRoot[2] * 4, 7}};
        // `into` holds a unit already, so that "nothing added" compares something.
        addStats(*into, good.bytes(), expect);
        before = saveStats(*into, 0, 0);
    }
    // The unit is refused with an Error whose message holds `what`, and nothing is added.
    void refused(const std::string& bytes, const std::string& what,
                 StatsExpectation e = {2, 1000}) {
        try {
            addStats(*into, bytes, e);
            ADD_FAILURE() << "accepted; expected: " << what;
        } catch (const Error& err) {
            EXPECT_NE(std::string(err.what()).find(what), std::string::npos) << err.what();
        }
        EXPECT_EQ(saveStats(*into, 0, 0), before) << what;
    }
    void refused(const RawStats& s, const std::string& what) { refused(s.bytes(), what); }

    GuideParams params = splitting();
    std::unique_ptr<Guide> guide;
    std::unique_ptr<GuideStats> into;
    RawStats good;
    StatsExpectation expect{2, 1000};
    std::string before;
};

TEST_F(AddStats, AddsAUnitWrittenByHand) {
    addStats(*into, good.bytes(), expect);
    EXPECT_EQ(into->records(0), 20u);
    EXPECT_EQ(into->records(2), 40u);
    EXPECT_EQ(into->fractionRecords(0), 10u);
    EXPECT_EQ(into->cellSum(into->layout().leafRoot[0] * 4 + 1).hi.load(), uint64_t(1) << 17);
    EXPECT_EQ(into->boundsHi().x, 3.0f);
    // And what saveStats writes of it is what was written by hand, twice over.
    RawStats twice = good;
    for (auto& l : twice.leafEntries) {
        l.records *= 2, l.fractionRecords *= 2;
        for (auto& m : l.moments) m.second *= 2;
    }
    for (auto& c : twice.cellEntries) c.value *= 2;
    EXPECT_EQ(saveStats(*into, 2, 1000), twice.bytes());
}
TEST_F(AddStats, RefusesTruncatedBytes) {
    const std::string b = good.bytes();
    for (size_t n = 0; n < b.size(); ++n) refused(b.substr(0, n), "guide statistics: ");
}
TEST_F(AddStats, RefusesTrailingBytes) { refused(good.bytes() + "x", "after the end"); }
TEST_F(AddStats, RefusesAnotherMagic) { refused("TSGD" + good.bytes().substr(4), "magic"); }
TEST_F(AddStats, RefusesAnotherVersion) {
    std::string b = good.bytes();
    b[4] = 9;
    refused(b, "version 9");
}
TEST_F(AddStats, RefusesAnotherGuidesLayout) {
    auto other = GuideStats::next(Guide::first(), params);
    other->record(Point3f(1.5f, -0.5f, 1), Vector3f(0, 0, 1), 1.0f);
    refused(saveStats(*other, 2, 1000), "laid out");
}
TEST_F(AddStats, RefusesAnotherDigest) {
    RawStats s = good;
    s.digest ^= 1;
    refused(s, "another guide");
}
TEST_F(AddStats, RefusesAnotherCellCount) {
    RawStats s = good;
    s.cells += 4;
    refused(s, "laid out for");
}
TEST_F(AddStats, RefusesALeafOutOfRange) {
    RawStats s = good;
    s.leafEntries[1].index = s.leaves;
    refused(s, "out of range");
}
TEST_F(AddStats, RefusesACellOutOfRange) {
    RawStats s = good;
    s.cellEntries[1].index = s.cells;
    refused(s, "out of range");
}
TEST_F(AddStats, RefusesLeavesNotIncreasing) {
    RawStats s = good;
    s.leafEntries[1].index = s.leafEntries[0].index;
    refused(s, "not strictly increasing");
}
TEST_F(AddStats, RefusesLeavesFalling) {
    RawStats s = good;
    std::swap(s.leafEntries[0], s.leafEntries[1]);
    refused(s, "out of range");
}
TEST_F(AddStats, RefusesCellsNotIncreasing) {
    RawStats s = good;
    s.cellEntries[1].index = s.cellEntries[0].index;
    refused(s, "not strictly increasing");
}
TEST_F(AddStats, RefusesAnotherIteration) {
    refused(good.bytes(), "iteration 2, not 3", {3, 1000});
}
TEST_F(AddStats, RefusesAnotherSampleCount) {
    refused(good.bytes(), "1000 samples, not 999", {2, 999});
}
TEST_F(AddStats, RefusesTooManyRecordsInALeaf) {
    RawStats s = good;
    s.leafEntries[1].records = 1000 * kMaxRecordsPerPath + 1;
    refused(s, "records in leaf 2, more than 1000 paths");
}
TEST_F(AddStats, RefusesTooManyRecordsInAll) {
    RawStats s = good;
    s.leafEntries[0].records = s.leafEntries[1].records = 1000 * kMaxRecordsPerPath / 2 + 1;
    refused(s, "records in all");
}
TEST_F(AddStats, RefusesFractionRecordsAboveRecords) {
    RawStats s = good;
    s.leafEntries[0].fractionRecords = 11;
    refused(s, "fraction records in leaf 0 of 10");
}
TEST_F(AddStats, RefusesACellAboveWhatItsRecordsCanSum) {
    RawStats s = good;
    s.cellEntries[0].value = (u128(10) << 84) + 1;
    refused(s, "above what the 10 records");
}
TEST_F(AddStats, AcceptsACellAtWhatItsRecordsCanSum) {
    RawStats s = good;
    s.cellEntries[0].value = u128(10) << 84;
    EXPECT_NO_THROW(addStats(*into, s.bytes(), expect));
}
TEST_F(AddStats, RefusesAMomentAboveWhatItsRecordsCanSum) {
    RawStats s = good;
    s.leafEntries[0].moments[0].second = (u128(5) << 84) + 1;
    refused(s, "above what 5 records");
}
TEST_F(AddStats, RefusesACellInALeafWithoutRecords) {
    RawStats s = good;
    s.cellEntries[1].index = into->layout().leafRoot[3] * 4;
    refused(s, "no records");
}
TEST_F(AddStats, RefusesAMomentInALeafWithoutRecords) {
    RawStats s = good;
    s.leafEntries[1].moments = {{2, 1}};
    refused(s, "no fraction records");
}
TEST_F(AddStats, RefusesNanBounds) {
    RawStats s = good;
    s.lo[1] = NAN;
    refused(s, "not finite");
}
TEST_F(AddStats, RefusesInfiniteBounds) {
    RawStats s = good;
    s.hi[2] = INFINITY;
    refused(s, "not finite");
}
TEST_F(AddStats, RefusesInvertedBounds) {
    RawStats s = good;
    s.lo[0] = 4;
    refused(s, "inverted");
}
TEST_F(AddStats, RefusesBoundsWithoutRecords) {
    RawStats s = good;
    s.leafEntries.clear(), s.cellEntries.clear();
    refused(s, "bounds without records");
}
TEST_F(AddStats, RefusesASumThatWouldOverflow) {
    RawStats s = good;
    s.samples = uint64_t(1) << 44;
    s.leafEntries[0].records = uint64_t(1) << 44;
    s.cellEntries[0].value = u128(1) << 127;
    addStats(*into, s.bytes(), {2, s.samples});
    before = saveStats(*into, 0, 0);
    refused(s.bytes(), "overflow", {2, s.samples});
}

// The units of an iteration (tiles of the image, here boxes of space) added one by one, in
// any order, hold what one statistics recorded over the whole: the same integers and bounds,
// and learn() gives the same guide. From the first guide (whose cube comes from the bounds)
// and from a later one.
TEST(GuideWire, UnitsAddUpToTheWhole) {
    const GuideParams params = splitting();
    for (int iterations : {0, 2}) {
        const Guide g = trained(iterations, 20000, params);
        auto whole = GuideStats::next(g, params), sum = GuideStats::next(g, params);
        std::vector<std::string> units;
        for (int t = 0; t < 16; ++t) {
            // Tile t: a column of the box; its records in one statistics and in the unit's own.
            const float x0 = 1 + 0.125f * t;
            auto unit = GuideStats::next(g, params);
            for (const Rec& r : records(g, 3000, uint32_t(100 + t), Point3f(x0, -1, 0),
                                        Point3f(x0 + 0.125f, 0, 2))) {
                recordInto(*whole, r);
                recordInto(*unit, r);
            }
            units.push_back(saveStats(*unit, 7, 3000));
        }
        std::mt19937 rng(9);
        std::shuffle(units.begin(), units.end(), rng);
        for (const std::string& u : units) addStats(*sum, u, {7, 3000});
        EXPECT_EQ(saveStats(*sum, 7, 48000), saveStats(*whole, 7, 48000)) << iterations;
        const Guide a = learn(*whole, 4, params), b = learn(*sum, 4, params);
        EXPECT_TRUE(a.layout().hasCube());
        EXPECT_GT(a.spatialLeaves(), g.spatialLeaves());
        EXPECT_EQ(saveGuide(a), saveGuide(b)) << iterations;
        std::cout << "iteration after " << iterations << ": a unit's statistics take "
                  << units[0].size() << " bytes\n";
    }
}

// ---- Parameters

TEST(GuideConfig, SetsTheIntegratorsParameters) {
    GuideConfig c;
    std::string why = "x";
    EXPECT_TRUE(setGuideParameter(c, "trainingSpp", 4, &why));
    EXPECT_TRUE(why.empty());
    EXPECT_TRUE(setGuideParameter(c, "trainingBudget", 0.25, &why));
    EXPECT_TRUE(setGuideParameter(c, "spatialThreshold", 100.5, &why));
    EXPECT_TRUE(setGuideParameter(c, "directionalThreshold", 0.02, &why));
    EXPECT_TRUE(setGuideParameter(c, "guideKiB", 128, &why));
    EXPECT_TRUE(why.empty());
    EXPECT_EQ(c.trainingSpp, 4);
    EXPECT_EQ(c.trainingBudget, 0.25f);
    EXPECT_EQ(c.params.spatialThreshold, 100.5);
    EXPECT_EQ(c.params.directionalThreshold, double(0.02f));  // a float, as the XML's
    EXPECT_EQ(c.params.maxBytes, size_t(128) << 10);
    EXPECT_EQ(GuideConfig().params.directionalThreshold, double(0.01f));
}
TEST(GuideConfig, RefusesWhatTheIntegratorRefuses) {
    const std::pair<const char*, double> bad[] = {
        {"trainingSpp", 0},          {"trainingSpp", 1.5},        {"trainingBudget", -1},
        {"trainingBudget", 65},      {"trainingBudget", NAN},     {"spatialThreshold", 0.5},
        {"directionalThreshold", 0}, {"directionalThreshold", 1}, {"guideKiB", 63},
        {"guideKiB", 1e12}};
    for (auto [name, value] : bad) {
        GuideConfig c;
        std::string why;
        EXPECT_TRUE(setGuideParameter(c, name, value, &why)) << name;
        EXPECT_FALSE(why.empty()) << name << " " << value;
        EXPECT_EQ(c.trainingSpp, 1);
        EXPECT_EQ(c.trainingBudget, 0.125f);
        EXPECT_EQ(c.params.spatialThreshold, 12000);
        EXPECT_EQ(c.params.maxBytes, size_t(16) << 20);
    }
    std::string why;
    GuideConfig c;
    setGuideParameter(c, "trainingSpp", 0, &why);
    EXPECT_EQ(why, "must be at least 1");
    EXPECT_FALSE(setGuideParameter(c, "bsdfFraction", 0.5, &why));
    EXPECT_FALSE(setGuideParameter(c, "maxDepth", 3, nullptr));
}
TEST(GuideConfig, SchedulesDoublingIterationsWithinTheBudget) {
    GuideConfig c;
    EXPECT_EQ(trainingSchedule(c, 256), (std::vector<uint64_t>{1, 2, 4, 8, 16}));
    c.trainingSpp = 3;
    c.trainingBudget = 0.5f;
    EXPECT_EQ(trainingSchedule(c, 64), (std::vector<uint64_t>{3, 6, 12}));
    c.trainingBudget = 0;
    EXPECT_TRUE(trainingSchedule(c, 64).empty());
    c.trainingBudget = 64;
    // 3, 6, ... 3 * 2^62: doubling stops before it would overflow.
    EXPECT_EQ(trainingSchedule(c, ~uint64_t(0)).size(), 63u);
}

// ---- The farm, emulated in one process

constexpr int kRes = 48, kTile = 16;
constexpr uint64_t kSpp = 16, kSeed = 9;

// Tessera's Cornell box with its mirror and glass spheres, at 48 x 48, with path_guided
// training on half the image's samples (1, 2 and 4 spp) and splitting its space early. The
// guide is kept whatever it gains (minGain 0), unless a test asks otherwise.
struct GuidedSetup {
    float trainingBudget = 0.5f;
    float minGain = 0;
};

std::string guidedParams(const GuidedSetup& g) {
    return fmt::format(
        "<float name=\"trainingBudget\" value=\"{}\"/>"
        "<float name=\"spatialThreshold\" value=\"150\"/>"
        "<float name=\"directionalThreshold\" value=\"0.03\"/>"
        "<float name=\"minGain\" value=\"{}\"/>",
        g.trainingBudget, g.minGain);
}

// The box with the integrator element `integrator`.
std::shared_ptr<Scene> box(const std::string& integrator) {
    const std::string meshes = testscenes::causticBoxMeshes();
    const std::string xml = fmt::format(
        "<scene>\n{}\n"
        "<camera type=\"perspective\"><float name=\"fov\" value=\"38\"/>"
        "<integer name=\"width\" value=\"{}\"/><integer name=\"height\" value=\"{}\"/>"
        "<transform name=\"toWorld\"><lookat origin=\"0,1,3.7\" target=\"0,1,0\" up=\"0,1,0\"/>"
        "</transform><rfilter type=\"gaussian\"/></camera>\n"
        "<sampler type=\"independent\"><integer name=\"sampleCount\" value=\"{}\"/></sampler>\n"
        "{}</scene>\n",
        integrator, kRes, kRes, kSpp, meshes);
    return std::static_pointer_cast<Scene>(
        loadSceneString(xml, "guided-farm.xml", std::string(TESSERA_SCENES_DIR) + "/cbox"));
}

std::shared_ptr<Scene> guidedBox(const GuidedSetup& g = {}) {
    return box("<integrator type=\"path_guided\">" + guidedParams(g) + "</integrator>");
}

// A local render's training options for the box.
TrainingOptions localTraining() {
    TrainingOptions to;
    to.tileSize = kTile;
    to.seed = kSeed;
    return to;
}

// The coordinator's reading of the same parameters (guide_config.h).
GuideConfig farmConfig(const GuidedSetup& g = {}) {
    GuideConfig c;
    std::string why;
    EXPECT_TRUE(setGuideParameter(c, "trainingBudget", g.trainingBudget, &why));
    EXPECT_TRUE(setGuideParameter(c, "spatialThreshold", 150, &why));
    EXPECT_TRUE(setGuideParameter(c, "directionalThreshold", 0.03, &why));
    EXPECT_TRUE(setGuideParameter(c, "minGain", g.minGain, &why));
    EXPECT_TRUE(why.empty());
    return c;
}

// Renders `tiles` (samples [range)) one per unit, on two threads, each unit bound to `state`
// and, with `withStats`, to statistics of its own; returns the units' tiles and their
// statistics' bytes, in the order of `tiles`.
struct Units {
    std::vector<WeightedTile> tiles;
    std::vector<std::string> stats;
};
Units renderUnits(const Scene& scene, const Trainable& t, const TrainedState& state,
                  const std::vector<Rect>& tiles, SampleRange range, uint64_t seed,
                  uint32_t iteration, bool withStats) {
    Units u;
    u.tiles.resize(tiles.size());
    u.stats.resize(tiles.size());
    auto worker = [&](size_t first) {
        auto sampler = scene.sampler()->clone();
        for (size_t i = first; i < tiles.size(); i += 2) {
            std::unique_ptr<UnitStatistics> stats = withStats ? t.statisticsFor(state) : nullptr;
            {
                ThreadTraining bound(t, state, stats.get());
                renderTile(scene, tiles[i], range, seed, *sampler, u.tiles[i]);
            }
            if (stats)
                u.stats[i] = stats->bytes(iteration, uint64_t(tiles[i].area()) * range.count());
        }
    };
    std::thread a(worker, 0), b(worker, 1);
    a.join();
    b.join();
    return u;
}

bool sameTile(const WeightedTile& a, const WeightedTile& b) {
    return a.region.x0 == b.region.x0 && a.region.y0 == b.region.y0 && a.region.x1 == b.region.x1 &&
           a.region.y1 == b.region.y1 && sameBits(a.rgbw, b.rgbw) && a.count == b.count &&
           a.invalidSamples == b.invalidSamples;
}

// The farm's training, as the coordinator runs it: per iteration, every tile a unit bound to
// the iteration's state, whose statistics are added in reverse order and learnt from, until
// the schedule ends or the guide does not pay (keepsGuide). Returns the image's state.
struct FarmTraining {
    std::shared_ptr<const TrainedState> state;
    Guide guide = Guide::first();
    size_t iterations = 0;
    bool ended = false;
    double ratio = -1;  // the last iteration's GuideStats::momentRatio
    size_t statsBytes = 0;
};
FarmTraining trainOnFarm(const Scene& farmScene, const GuideConfig& config,
                         const std::vector<Rect>& tiles) {
    const Trainable& t = *farmScene.integrator()->trainable();
    const std::vector<uint64_t> schedule = trainingSchedule(config, kSpp);
    EXPECT_EQ(schedule, t.trainingSchedule(kSpp));
    FarmTraining f;
    f.state = t.initialState();
    uint64_t first = 0;
    for (uint32_t k = 0; k < schedule.size(); ++k) {
        const SampleRange range{first, first + schedule[k]};
        Units u = renderUnits(farmScene, t, *f.state, tiles, range, trainingSeed(kSeed), k, true);
        auto stats = GuideStats::next(f.guide, config.params);
        for (size_t i = tiles.size(); i-- > 0;) {
            addStats(*stats, u.stats[i], {k, uint64_t(tiles[i].area()) * schedule[k]});
            f.statsBytes = std::max(f.statsBytes, u.stats[i].size());
        }
        f.iterations = k + 1;
        first = range.end;
        f.ratio = stats->momentRatio();
        if (!keepsGuide(config, k, schedule.size(), f.ratio)) {
            f.ended = true;
            f.guide = Guide::first();
            f.state = t.initialState();
            break;
        }
        f.guide = learn(*stats, double(schedule[k]), config.params);
        f.state = t.loadState(saveGuide(f.guide));
    }
    return f;
}

// The local render: trainIntegrator, then the image's tiles with what it learnt. The farm's:
// per iteration, every tile a unit that renders bound to the iteration's state (the first,
// then the guide a coordinator learnt, shipped as bytes) and returns its statistics' bytes;
// the coordinator adds them in another order into statistics laid out from the same guide
// and learns; the image's units render bound to the last state. The tiles are the same bits.
TEST(GuidedFarm, TrainingUnitByUnitGivesTheLocalImageBitForBit) {
    // Two instances of the scene: the farm's integrator never trains itself, so nothing of
    // the local training can reach its image.
    auto scene = guidedBox(), farmScene = guidedBox();
    const Trainable& t = *farmScene->integrator()->trainable();
    const auto tiles = makeTiles(kRes, kRes, kTile);
    ASSERT_EQ(tiles.size(), 9u);
    const SampleRange image{0, kSpp};

    const TrainingResult trained = trainIntegrator(*scene, kSpp, localTraining());
    ASSERT_EQ(trained.iterations, 3u);
    EXPECT_FALSE(trained.ended);
    std::vector<WeightedTile> local(tiles.size());
    auto sampler = scene->sampler()->clone();
    for (size_t i = 0; i < tiles.size(); ++i)
        renderTile(*scene, tiles[i], image, kSeed, *sampler, local[i]);

    const FarmTraining f = trainOnFarm(*farmScene, farmConfig(), tiles);
    EXPECT_EQ(f.iterations, 3u);
    EXPECT_FALSE(f.ended);
    EXPECT_GT(f.guide.spatialLeaves(), 8u);  // it learnt, and split its space
    std::cout << "guide: " << f.guide.spatialLeaves() << " leaves, " << saveGuide(f.guide).size()
              << " bytes; a unit's statistics at most " << f.statsBytes << " bytes\n";

    const Units farm = renderUnits(*farmScene, t, *f.state, tiles, image, kSeed, 0, false);
    for (size_t i = 0; i < tiles.size(); ++i) EXPECT_TRUE(sameTile(local[i], farm.tiles[i])) << i;
    // The comparison can fail: untrained, the same samples give other bits.
    const Units untrained =
        renderUnits(*farmScene, t, *t.initialState(), tiles, image, kSeed, 0, false);
    size_t differ = 0;
    for (size_t i = 0; i < tiles.size(); ++i) differ += !sameTile(local[i], untrained.tiles[i]);
    EXPECT_EQ(differ, tiles.size());
    // Unbound, a thread renders with what its integrator learnt itself: the local scene's the
    // local image, the farm scene's (which never trained) the untrained one.
    WeightedTile again, never;
    renderTile(*scene, tiles[4], image, kSeed, *sampler, again);
    EXPECT_TRUE(sameTile(local[4], again));
    farmScene->integrator()->trainable()->startTraining();
    renderTile(*farmScene, tiles[4], image, kSeed, *sampler, never);
    EXPECT_TRUE(sameTile(untrained.tiles[4], never));
}

// A guide that does not pay ends the training at the same iteration locally and on the farm,
// before the end of its schedule, and both images are then rendered without a guide: path_mis's
// image of the same samples.
TEST(GuidedFarm, AGuideThatDoesNotPayIsLeftOutAlike) {
    const GuidedSetup setup{2.0f, 0.99f};  // 1, 2, 4, 8 and 16 spp planned; no guide gains 99%
    auto scene = guidedBox(setup), farmScene = guidedBox(setup);
    const Trainable& t = *farmScene->integrator()->trainable();
    const auto tiles = makeTiles(kRes, kRes, kTile);
    const SampleRange image{0, kSpp};
    const TrainingResult trained = trainIntegrator(*scene, kSpp, localTraining());
    EXPECT_EQ(trained.planned, 5u);
    EXPECT_TRUE(trained.ended);
    EXPECT_EQ(trained.iterations, kFirstJudged + 1);
    EXPECT_NE(trained.why.find("minGain 99%"), std::string::npos) << trained.why;

    const FarmTraining f = trainOnFarm(*farmScene, farmConfig(setup), tiles);
    EXPECT_TRUE(f.ended);
    EXPECT_EQ(f.iterations, trained.iterations);
    // The local render judged the guide by the farm's figure.
    const std::string gain = fmt::format("by {:.1f}%", 100 * (1 - f.ratio));
    EXPECT_NE(trained.why.find(gain), std::string::npos) << trained.why << " vs " << gain;

    auto pathMis = box("<integrator type=\"path_mis\"/>");
    auto sampler = scene->sampler()->clone();
    const Units farm = renderUnits(*farmScene, t, *f.state, tiles, image, kSeed, 0, false);
    for (size_t i = 0; i < tiles.size(); ++i) {
        WeightedTile local, mis;
        renderTile(*scene, tiles[i], image, kSeed, *sampler, local);
        renderTile(*pathMis, tiles[i], image, kSeed, *sampler, mis);
        EXPECT_TRUE(sameTile(local, farm.tiles[i])) << i;
        EXPECT_TRUE(sameTile(local, mis)) << i;
    }
    // With the guide kept, the same samples give other bits.
    auto kept = guidedBox({2.0f, 0.0f});
    trainIntegrator(*kept, kSpp, localTraining());
    WeightedTile guided, mis;
    renderTile(*kept, tiles[4], image, kSeed, *sampler, guided);
    renderTile(*pathMis, tiles[4], image, kSeed, *sampler, mis);
    EXPECT_FALSE(sameTile(guided, mis));
}

// A binding refuses states and statistics that do not belong together.
TEST(GuidedFarm, BindingRefusesStatisticsOfAnotherState) {
    auto scene = guidedBox();
    const Trainable& t = *scene->integrator()->trainable();
    auto a = t.initialState(), b = t.initialState();
    auto stats = t.statisticsFor(*a);
    EXPECT_THROW({ ThreadTraining bound(t, *b, stats.get()); }, Error);
    EXPECT_NO_THROW({ ThreadTraining bound(t, *a, stats.get()); });
    EXPECT_THROW(t.loadState("not a guide"), Error);
}

}  // namespace guide_wire_test
}  // namespace tessera
