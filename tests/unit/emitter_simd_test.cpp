// The emitter test over SIMD lanes (mayHitLanes, geometry/emitter_triangles.h) answers as
// EmitterTriangles::mayHit does, ray for ray, on every Highway target this build compiles that
// the CPU running the test supports: rays aimed at a light's two triangles, near their edges,
// past them and away from them, grazing, from far and from close, with bounded and unbounded
// maxt, and rays with a NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "simd_targets.h"
#include "tessera/render/geometry/emitter_triangles.h"

namespace tessera {
namespace {

TEST(EmitterSimd, LanesAnswerAsMayHitOnEveryTarget) {
    EmitterTriangles table;
    const Point3f a(-0.24f, 1.58f, -0.22f), b(0.23f, 1.58f, -0.22f), c(0.23f, 1.58f, 0.16f),
        e(-0.24f, 1.58f, 0.16f);
    table.add(a, b, c);
    table.add(a, c, e);
    // A tilted triangle farther from the origin as well.
    table.add(Point3f(100, 200, -300), Point3f(103, 200, -299), Point3f(100, 202, -300));

    std::mt19937 rng(7);
    std::uniform_real_distribution<float> uni(-1.0f, 1.0f), pos(0.0f, 1.0f);
    std::vector<Ray3f> rays;
    while (rays.size() < 5000) {
        // Over the light and around it: a ninth of the targets lies on it.
        Point3f target = a + (b - a) * (3 * pos(rng) - 1) + (e - a) * (3 * pos(rng) - 1);
        if (rays.size() % 5 == 4) target = Point3f(100 + pos(rng) * 3, 200 + pos(rng), -300);
        Point3f o(uni(rng) * 3, uni(rng) * 3, uni(rng) * 3);
        // A fifth of the rays nearly parallel to the light's plane.
        if (rays.size() % 5 == 1) o.y = target.y + uni(rng) * 1e-4f;
        Vector3f d = normalize(target - o);
        if (rays.size() % 7 == 3) d = -d;  // away from it
        Ray3f r(o, d);
        if (rays.size() % 3 == 0) r.maxt = norm(target - o) * (1 + uni(rng) * 1e-3f);
        rays.push_back(r);
    }
    rays[10].d.x = std::nanf("");
    rays[11].o.y = std::nanf("");

    using E = EmitterRayLanes;
    const size_t n = rays.size(), m = (n + kEmitterRayPad - 1) / kEmitterRayPad * kEmitterRayPad;
    std::vector<std::vector<float>> in(E::kIns, std::vector<float>(m)), out(E::kOuts);
    for (size_t k = 0; k < n; ++k) {
        const Ray3f& r = rays[k];
        const float v[E::kIns] = {r.o.x, r.o.y, r.o.z, r.d.x, r.d.y, r.d.z, r.mint, r.maxt};
        for (int q = 0; q < E::kIns; ++q) in[size_t(q)][k] = v[q];
    }
    size_t may = 0;
    for (const Ray3f& r : rays) may += table.mayHit(r);
    // The rays must exercise both answers.
    EXPECT_GT(may, n / 10);
    EXPECT_LT(may, n - n / 10);

    const std::string names = testing::forEachSimdTarget([&](const char* target) {
        ASSERT_TRUE(mayHitLanes(table, testing::bindLanes<E>(in, out, n, m))) << target;
        for (size_t k = 0; k < n; ++k)
            ASSERT_EQ(out[0][k], table.mayHit(rays[k]) ? 1.0f : 0.0f) << target << ", ray " << k;
    });
    std::printf("targets compared: %s; %zu of %zu rays may hit\n", names.c_str(), may, n);
}

}  // namespace
}  // namespace tessera
