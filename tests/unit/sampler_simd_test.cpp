// The samplers' batched draw (Sampler::values, SIMD kernels picked at run time) gives exactly
// the numbers of the scalar value(), on every Highway target this build compiles that the
// CPU running the test supports: the same image whichever CPU a worker has.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "project_scene.h"
#include "tessera/image.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

struct Named {
    std::string name;
    int replicate;  // -1: the default
};

std::shared_ptr<Sampler> make(const Named& n) {
    PropertyList p;
    p.setInteger("sampleCount", 16);
    if (n.replicate >= 0) p.setInteger("replicate", n.replicate);
    return std::static_pointer_cast<Sampler>(ObjectFactory::create("sampler/" + n.name, p));
}

// Every replicate parity (zsobol's odd and even digit counts), one randomisation, the
// smallest and largest replicates.
const std::vector<Named> kSamplers = {
    {"independent", -1}, {"sobol", -1}, {"sobol", 0},       {"sobol", 1},
    {"sobol", 2},        {"sobol", 64}, {"sobol", 1 << 20}, {"zsobol", -1},
    {"zsobol", 1},       {"zsobol", 2}, {"zsobol", 16},     {"zsobol", 1 << 16},
};

using testing::bitsOf;

// How a call's lanes are laid out: random identities, or neighbouring pixels at one sample
// index as the wavefront asks for them (4x4 blocks in order, one first dimension), all of
// them, a sparse subset in order (paths that ended), or in a random order.
enum class Layout { Random, Blocks, SparseBlocks, ShuffledBlocks };

SampleId blockSample(uint32_t item, uint32_t x0, uint32_t y0, uint64_t seed, uint64_t index) {
    const uint32_t block = item / 16, x = (block % 8) * 4 + item % 4,
                   y = (block / 8) * 4 + item / 4 % 4;
    return makeSampleId(seed, x0 + x, y0 + y, index);
}

// One call of values() over `n` of `total` lanes, `count` dimensions each from a first
// dimension (odd ones included, unless `even`), compared with value(); the lanes not asked
// for must be left alone.
void checkCall(const Sampler& s, std::mt19937_64& rng, uint32_t total, uint32_t n, uint32_t count,
               bool even, Layout layout, const std::string& where) {
    std::vector<SampleId> ids(total);
    std::vector<uint32_t> first(total), lanes(total);
    // A block's origin anywhere, beyond zsobol's tiles too; its sample index beyond 32 bits
    // now and then.
    const uint32_t x0 = uint32_t(rng() % 100000), y0 = uint32_t(rng() % 100000);
    const uint64_t blockIndex = (rng() & 1) ? rng() : rng() % 4096, blockSeed = rng();
    const uint32_t blockFirst = uint32_t(rng() % 40);
    for (uint32_t i = 0; i < total; ++i) {
        lanes[i] = i;
        if (layout != Layout::Random) {
            ids[i] = blockSample(i, x0, y0, blockSeed, blockIndex);
            first[i] = even ? blockFirst & ~1u : blockFirst;
            continue;
        }
        // Pixels beyond zsobol's tiles, sample indices beyond 32 bits, now and then a pixel's
        // neighbours and one seed for all.
        const uint64_t r = rng();
        const uint32_t px = (r & 1) ? uint32_t(rng() % 100000) : uint32_t(i % 7);
        const uint32_t py = (r & 2) ? uint32_t(rng() % 100000) : uint32_t(i / 7);
        const uint64_t seed = (r & 4) ? rng() : 42;
        const uint64_t index = (r & 8) ? rng() : rng() % 4096;
        ids[i] = makeSampleId(seed, px, py, index);
        first[i] = uint32_t(rng() % 40);
        if (even) first[i] &= ~1u;
    }
    if (layout == Layout::Random || layout == Layout::ShuffledBlocks)
        std::shuffle(lanes.begin(), lanes.end(), rng);
    if (layout == Layout::SparseBlocks) {
        std::vector<uint32_t> kept;
        for (uint32_t l : lanes)
            if (rng() % 10 < 7) kept.push_back(l);
        lanes = kept;
        n = std::min<uint32_t>(n, uint32_t(lanes.size()));
    }
    lanes.resize(n);
    // Every sample prepared, as the wavefront's are when they start (all lanes, in order).
    std::vector<uint32_t> all(total);
    for (uint32_t i = 0; i < total; ++i) all[i] = i;
    s.prepare(ids.data(), all.data(), total);
    const float untouched = -1.0f;
    std::vector<float> out(size_t(total) * count, untouched);
    s.values(ids.data(), first.data(), lanes.data(), n, count, out.data());
    std::vector<bool> asked(total, false);
    for (uint32_t l : lanes) asked[l] = true;
    for (uint32_t l = 0; l < total; ++l)
        for (uint32_t j = 0; j < count; ++j) {
            const float got = out[size_t(l) * count + j];
            if (!asked[l]) {
                ASSERT_EQ(bitsOf(got), bitsOf(untouched)) << where << ": lane " << l << " written";
                continue;
            }
            ASSERT_EQ(bitsOf(got), bitsOf(s.value(ids[l], first[l] + j)))
                << where << ": lane " << l << " of " << n << ", dimension " << first[l] + j
                << ", seed " << ids[l].seed << ", pixel " << ids[l].px << "," << ids[l].py
                << ", index " << ids[l].index;
        }
}

void checkSampler(const Named& named, const std::string& target) {
    auto s = make(named);
    const std::string where =
        target + " " + named.name + " replicate " + std::to_string(named.replicate);
    std::mt19937_64 rng(0x5eed + named.replicate);
    // Lane counts around the kernels' vectors and blocks; the wavefront's pair-aligned
    // calls (even first dimension, 4 and 6 dimensions) and odd ones.
    for (uint32_t n : {1u, 2u, 3u, 7u, 8u, 15u, 16u, 17u, 63u, 64u, 65u, 130u, 300u})
        for (uint32_t count : {1u, 2u, 3u, 4u, 6u, 7u, 10u}) {
            for (Layout layout :
                 {Layout::Random, Layout::Blocks, Layout::SparseBlocks, Layout::ShuffledBlocks}) {
                checkCall(*s, rng, n + n / 3, n, count, true, layout, where);
                checkCall(*s, rng, n + 5, n, count, false, layout, where);
            }
            if (::testing::Test::HasFatalFailure()) return;
        }
}

TEST(SamplerSimd, BatchEqualsScalarOnEveryTarget) {
    const std::vector<int64_t> targets = hwy::SupportedAndGeneratedTargets();
    ASSERT_FALSE(targets.empty());
    std::string names;
    for (int64_t target : targets) {
        hwy::SetSupportedTargetsForTest(target);
        names += std::string(names.empty() ? "" : ", ") + hwy::TargetName(target);
        for (const Named& named : kSamplers) {
            checkSampler(named, hwy::TargetName(target));
            if (HasFatalFailure()) break;
        }
        if (HasFatalFailure()) break;
    }
    hwy::SetSupportedTargetsForTest(0);
    RecordProperty("targets", names);
    std::printf("targets compared: %s\n", names.c_str());
}

// A batch whose lanes share nothing but the call: every sampler prepares each lane as it
// prepares that lane alone, and gives it the numbers it gives that lane alone (no state
// carried between lanes or calls).
TEST(SamplerSimd, LanesAreIndependentOfEachOther) {
    for (const Named& named : kSamplers) {
        auto s = make(named);
        std::vector<SampleId> ids;
        // Neighbours (what prepare() takes from the lane before), then scattered pixels.
        for (uint32_t i = 0; i < 40; ++i) ids.push_back(blockSample(i, 8190, 30, 7, 3));
        for (uint32_t i = 0; i < 30; ++i) ids.push_back(makeSampleId(7, i, 2 * i, i * 31));
        std::vector<uint32_t> first(ids.size(), 4), all(ids.size());
        for (uint32_t i = 0; i < all.size(); ++i) all[i] = i;
        std::vector<SampleId> single = ids;
        s->prepare(ids.data(), all.data(), uint32_t(all.size()));
        for (uint32_t i = 0; i < all.size(); ++i) {
            s->prepare(single.data(), &all[i], 1);
            ASSERT_EQ(ids[i].key, single[i].key) << named.name << " lane " << i;
            ASSERT_EQ(ids[i].point, single[i].point) << named.name << " lane " << i;
        }
        const uint32_t count = 6;
        std::vector<float> together(ids.size() * count), alone(ids.size() * count);
        s->values(ids.data(), first.data(), all.data(), uint32_t(all.size()), count,
                  together.data());
        for (uint32_t i = 0; i < all.size(); ++i)
            s->values(ids.data(), first.data(), &all[i], 1, count, alone.data());
        for (size_t k = 0; k < together.size(); ++k)
            ASSERT_EQ(bitsOf(together[k]), bitsOf(alone[k])) << named.name << " value " << k;
    }
}

// The wavefront renderer's images, bit for bit, are the same on every target as with the
// scalar fallback, which draws with the samplers' scalar loop.
TEST(SamplerSimd, SameImageOnEveryTarget) {
    for (const char* sampler : {"independent", "sobol", "zsobol"})
        for (const char* integrator : {"path_mis", "direct_mis"}) {
            auto scene = testscenes::projectScene("cbox.xml", integrator, 20, sampler);
            LocalRenderOptions o;
            o.spp = 8;
            o.seed = 11;
            o.threads = 1;  // one order of the sums
            std::vector<Image> images;
            std::vector<std::string> names;
            for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
                hwy::SetSupportedTargetsForTest(target);
                images.push_back(renderLocal(*scene, o).accumulator.resolve());
                names.emplace_back(hwy::TargetName(target));
            }
            hwy::SetSupportedTargetsForTest(0);
            ASSERT_GE(images.size(), 1u);
            for (size_t t = 1; t < images.size(); ++t)
                for (size_t i = 0; i < images[0].rgb.size(); ++i)
                    ASSERT_EQ(bitsOf(images[t].rgb[i]), bitsOf(images[0].rgb[i]))
                        << sampler << " " << integrator << ": " << names[t] << " against "
                        << names[0] << ", value " << i;
        }
}

}  // namespace
}  // namespace tessera
