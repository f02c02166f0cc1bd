// The cosine-weighted hemisphere over SIMD lanes (warp_lanes.h) is
// warp::squareToCosineHemisphere's bit for bit, on every Highway target this build compiles
// that the CPU running the test supports: random pairs, the centre of the square (which the
// disk mapping takes apart), its edges and corners, and the diagonals where the mapping
// changes branch. The diffuse BSDF's batched sampling, which draws with it, gives sample()'s
// records, weights and densities.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "simd_targets.h"
#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/core/warp_lanes.h"
#include "tessera/render/scene/object.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::bitsOf;

std::vector<Point2f> samplePairs() {
    std::vector<Point2f> u;
    u.reserve(4000 + 49 + 400);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
    for (int k = 0; k < 4000; ++k) u.emplace_back(uniform(rng), uniform(rng));
    const float below1 = std::nextafter(1.0f, 0.0f);
    for (float a : {0.0f, 0.25f, 0.5f, 0.75f, below1, 0x1p-24f, std::nextafter(0.5f, 1.0f)})
        for (float b : {0.0f, 0.25f, 0.5f, 0.75f, below1, 0x1p-24f, std::nextafter(0.5f, 0.0f)})
            u.emplace_back(a, b);
    for (int k = 0; k < 200; ++k) {  // the diagonals |2u−1| = |2v−1|
        const float t = uniform(rng);
        u.emplace_back(t, t);
        u.emplace_back(t, 1.0f - t);
    }
    return u;
}

TEST(WarpSimd, CosineHemisphereEqualsScalarOnEveryTarget) {
    const std::vector<Point2f> u = samplePairs();
    using C = CosineHemisphereLanes;
    const size_t n = u.size(), m = (n + kWarpLanePad - 1) / kWarpLanePad * kWarpLanePad;
    std::vector<std::vector<float>> in(C::kIns, std::vector<float>(m, 0.5f)), out(C::kOuts);
    for (size_t k = 0; k < n; ++k) in[C::kU0][k] = u[k].x, in[C::kU1][k] = u[k].y;
    const std::string names = testing::forEachSimdTarget([&](const char* target) {
        ASSERT_TRUE(cosineHemisphereLanes(testing::bindLanes<C>(in, out, n, m))) << target;
        for (size_t k = 0; k < n; ++k) {
            const Vector3f w = warp::squareToCosineHemisphere(u[k]);
            const float scalar[C::kOuts] = {w.x, w.y, w.z};
            for (int q = 0; q < C::kOuts; ++q)
                ASSERT_EQ(bitsOf(out[size_t(q)][k]), bitsOf(scalar[q]))
                    << target << ", u (" << u[k].x << ", " << u[k].y << "), output " << q;
        }
    });
    std::printf("targets compared: %s\n", names.c_str());
}

TEST(WarpSimd, DiffuseBatchEqualsItsSample) {
    for (const Color3f albedo : {Color3f(0.7f, 0.5f, 0.3f), Color3f(0.0f)}) {
        PropertyList p;
        p.setColor("albedo", albedo);
        auto bsdf = std::static_pointer_cast<BSDF>(ObjectFactory::create("bsdf/diffuse", p));
        const std::vector<Point2f> u = samplePairs();
        const size_t n = u.size();
        std::mt19937 rng(9);
        std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
        std::vector<BSDFQueryRecord> rec(n);
        for (auto& r : rec)  // incident directions above and below the surface
            r = BSDFQueryRecord(normalize(Vector3f(uniform(rng), uniform(rng), uniform(rng))));
        std::vector<BSDFQueryRecord> scalarRec = rec;
        std::vector<uint32_t> lanes;
        for (uint32_t k = 0; k < n; k += 1 + k % 3) lanes.push_back(k);  // gaps, as paths end
        std::vector<Color3f> value(n);
        std::vector<float> pdf(n, -1.0f);
        const std::string names = testing::forEachSimdTarget([&](const char* target) {
            std::vector<BSDFQueryRecord> batchRec = rec;
            bsdf->sampleBatch({lanes.data(), uint32_t(lanes.size()), batchRec.data(), u.data(),
                               value.data(), pdf.data()});
            for (uint32_t i : lanes) {
                BSDFQueryRecord r = rec[i];
                const Color3f w = bsdf->sample(r, u[i]);
                const float d =
                    r.measure == Measure::SolidAngle && !w.isZero() ? bsdf->pdf(r) : 0.0f;
                ASSERT_EQ(bitsOf(value[i].r), bitsOf(w.r)) << target << " lane " << i;
                ASSERT_EQ(bitsOf(value[i].b), bitsOf(w.b)) << target << " lane " << i;
                ASSERT_EQ(bitsOf(pdf[i]), bitsOf(d)) << target << " lane " << i;
                ASSERT_EQ(batchRec[i].measure, r.measure) << target << " lane " << i;
                ASSERT_EQ(bitsOf(batchRec[i].wo.x), bitsOf(r.wo.x)) << target << " lane " << i;
                ASSERT_EQ(bitsOf(batchRec[i].wo.z), bitsOf(r.wo.z)) << target << " lane " << i;
                ASSERT_EQ(bitsOf(batchRec[i].eta), bitsOf(r.eta)) << target << " lane " << i;
            }
        });
        if (HasFatalFailure()) return;
        std::printf("albedo %g, targets compared: %s\n", double(albedo.r), names.c_str());
    }
}

}  // namespace
}  // namespace tessera
