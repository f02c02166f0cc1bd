// Reconstruction filters: integrals, support, border sizes, and that the image is
// normalised by the filter weights (a constant scene renders as that constant).
#include <gtest/gtest.h>

#include <cmath>

#include "tessera/render/filters/rfilter.h"
#include "tessera/render/render/render.h"
#include "tessera/render/render/splat.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

std::shared_ptr<ReconstructionFilter> makeFilter(const std::string& name, float radius = -1,
                                                 float stddev = -1) {
    PropertyList p;
    if (radius > 0) p.setFloat("radius", radius);
    if (stddev > 0) p.setFloat("stddev", stddev);
    auto obj = ObjectFactory::create("rfilter/" + name, p);
    obj->activate();
    return std::static_pointer_cast<ReconstructionFilter>(obj);
}

// Midpoint rule over [-r, r]; fine enough for smooth kernels, exact enough for the box.
double integrate(const ReconstructionFilter& f) {
    const int n = 200000;
    double r = f.radius(), h = 2 * r / n, s = 0;
    for (int i = 0; i < n; ++i) s += f.eval(float(-r + (i + 0.5) * h));
    return s * h;
}

TEST(Filter, DefaultRadii) {
    EXPECT_FLOAT_EQ(makeFilter("box")->radius(), 0.5f);
    EXPECT_FLOAT_EQ(makeFilter("tent")->radius(), 1.0f);
    EXPECT_FLOAT_EQ(makeFilter("gaussian")->radius(), 2.0f);
    EXPECT_FLOAT_EQ(makeFilter("mitchell")->radius(), 2.0f);
}

TEST(Filter, Integrals) {
    EXPECT_NEAR(integrate(*makeFilter("box")), 1.0, 1e-4);
    EXPECT_NEAR(integrate(*makeFilter("box", 1.5f)), 3.0, 1e-4);
    EXPECT_NEAR(integrate(*makeFilter("tent")), 1.0, 1e-6);
    EXPECT_NEAR(integrate(*makeFilter("tent", 2.5f)), 2.5, 1e-6);
    // Mitchell-Netravali integrates to 1 over its natural support [-2, 2]; scaled to radius r
    // it integrates to r / 2.
    EXPECT_NEAR(integrate(*makeFilter("mitchell")), 1.0, 1e-5);
    EXPECT_NEAR(integrate(*makeFilter("mitchell", 3.0f)), 1.5, 1e-5);
    // Gaussian shifted down to reach 0 at r: sigma sqrt(2 pi) erf(r / (sigma sqrt 2)) minus
    // the 2 r exp(-r^2 / 2 sigma^2) removed by the shift.
    for (float sigma : {0.5f, 1.0f}) {
        double r = 2.0, s = sigma;
        double expected = s * std::sqrt(2 * M_PI) * std::erf(r / (s * std::sqrt(2.0))) -
                          2 * r * std::exp(-r * r / (2 * s * s));
        EXPECT_NEAR(integrate(*makeFilter("gaussian", 2.0f, sigma)), expected, 1e-5) << sigma;
    }
}

TEST(Filter, SupportAndSymmetry) {
    for (const char* name : {"box", "tent", "gaussian", "mitchell"}) {
        auto f = makeFilter(name);
        float r = f->radius();
        EXPECT_EQ(f->eval(r + 1e-3f), 0.0f) << name;
        EXPECT_EQ(f->eval(-r - 1e-3f), 0.0f) << name;
        EXPECT_GT(f->eval(0.0f), 0.0f) << name;
        for (float x : {0.1f, 0.3f, 0.45f})
            EXPECT_NEAR(f->eval(x * r), f->eval(-x * r), 1e-6f) << name << " " << x;
    }
    // Gaussian and tent are non-negative everywhere; Mitchell has negative lobes.
    auto m = makeFilter("mitchell");
    EXPECT_LT(m->eval(1.5f), 0.0f);
}

TEST(Filter, BorderSizeIsCeilOfRadiusMinusHalf) {
    struct Case {
        const char* name;
        float radius;
        int border;
    } cases[] = {{"box", 0.5f, 0},      {"box", 0.4f, 0},      {"box", 0.75f, 1},
                 {"tent", 1.0f, 1},     {"tent", 1.5f, 1},     {"tent", 1.51f, 2},
                 {"gaussian", 2.0f, 2}, {"mitchell", 2.0f, 2}, {"gaussian", 3.2f, 3}};
    for (auto& c : cases)
        EXPECT_EQ(makeFilter(c.name, c.radius)->borderSize(), c.border)
            << c.name << " radius " << c.radius;
}

TEST(Filter, BadParameters) {
    EXPECT_THROW(makeFilter("gaussian", 100.0f), SceneError);
    PropertyList p;
    p.setFloat("stddev", -1.0f);
    EXPECT_THROW(ObjectFactory::create("rfilter/gaussian", p), SceneError);
    PropertyList q;
    q.setFloat("radius", 0.0f);
    EXPECT_THROW(ObjectFactory::create("rfilter/tent", q), SceneError);
}

// A scene with no geometry under `av` is radiance 1 everywhere: after dividing by the
// summed weights every pixel must be exactly 1, including the image edges, where part of
// the filter falls outside. Rendered with more tiles than one so that borders merge. With
// importance, a non-negative filter's pixels are exactly 1 too (each divides by its samples'
// weights); Mitchell's divide by their sample counts (its weights are signed), so only the
// mean over many samples is 1.
std::string constantScene(const char* filter, bool importance, int spp) {
    return std::string("<scene>\n<integrator type=\"av\"/>\n") +
           "<camera type=\"perspective\"><integer name=\"width\" value=\"19\"/>"
           "<integer name=\"height\" value=\"13\"/><rfilter type=\"" +
           filter + "\"><boolean name=\"importance\" value=\"" + (importance ? "true" : "false") +
           "\"/></rfilter></camera>\n<sampler type=\"independent\"><integer "
           "name=\"sampleCount\" value=\"" +
           std::to_string(spp) + "\"/></sampler>\n</scene>\n";
}

// splat adds to each pixel exactly what the filter's own eval gives it: eval(x) * eval(y) at
// the pixel's offset, for positions on and off pixel edges, just off them (0x1p-25 beside the
// tile's edge), at negative coordinates and outside the tile, whether the weights come inline
// (the box) or from the filter's evalRow.
void checkSplatWeights(const std::string& name, float radius) {
    auto f = makeFilter(name, radius);
    ASSERT_EQ(f->radius(), radius);
    WeightedTile t;
    t.allocate(Rect{2, 3, 9, 10}, 0, 16, 16);
    std::vector<Point2f> pos;
    for (float x : {2.0f, 2.25f, 3.0f, 4.999999f, 5.0f, 5.5f, 6.0f, 1.999f, 0x1.8p1f,
                    2.0f + 0x1p-25f, 0x1p-25f, -0.75f, -3.0f, 12.5f, 8.9999f})
        for (float y : {3.0f, 3.75f, 6.0f, 6.99f, 7.0f, 2.5f, -1.25f, 9.5f, 13.0f})
            pos.emplace_back(x, y);
    for (Point2f p : pos) {
        std::fill(t.rgbw.begin(), t.rgbw.end(), 0.0f);
        splat(t, *f, f->radius(), p, Color3f(1, 2, 3));
        for (int y = t.region.y0; y < t.region.y1; ++y)
            for (int x = t.region.x0; x < t.region.x1; ++x) {
                float w = f->eval(float(x) - (p.x - 0.5f)) * f->eval(float(y) - (p.y - 0.5f));
                const float* px = &t.rgbw[t.index(x, y) * 4];
                ASSERT_EQ(px[3], w)
                    << name << " " << p.x << "," << p.y << " pixel " << x << "," << y;
                ASSERT_EQ(px[1], 2 * w)
                    << name << " " << p.x << "," << p.y << " pixel " << x << "," << y;
            }
    }
}

TEST(FilterSplat, Box) { checkSplatWeights("box", 0.5f); }
TEST(FilterSplat, WideBox) { checkSplatWeights("box", 1.5f); }
TEST(FilterSplat, Tent) { checkSplatWeights("tent", 1.0f); }
TEST(FilterSplat, Gaussian) { checkSplatWeights("gaussian", 2.0f); }
TEST(FilterSplat, WideGaussian) { checkSplatWeights("gaussian", 3.3f); }
TEST(FilterSplat, Mitchell) { checkSplatWeights("mitchell", 2.0f); }

// The integer bounds splat takes are std::ceil's and std::floor's, on both sides of zero,
// on integers and beside them.
TEST(FilterSplat, CeilAndFloorToInt) {
    for (float v : {0.0f, -0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 2.999999f, -2.999999f, 3.0f, -3.0f,
                    0x1p-30f, -0x1p-30f, 1e6f + 0.5f, -1e6f - 0.5f, 8388607.5f, -8388607.5f,
                    16777216.0f, 1e9f, -1e9f}) {
        EXPECT_EQ(ceilToInt(v), int(std::ceil(v))) << v;
        EXPECT_EQ(floorToInt(v), int(std::floor(v))) << v;
    }
}

TEST(Filter, ImageIsNormalisedByTheWeights) {
    for (bool importance : {false, true})
        for (const char* f : {"box", "tent", "gaussian", "mitchell"}) {
            const bool exact = !importance || std::string(f) != "mitchell";
            const int spp = exact ? 3 : 64;
            auto scene = std::static_pointer_cast<Scene>(
                loadSceneString(constantScene(f, importance, spp), "c.xml", "."));
            EXPECT_EQ(scene->camera()->filter()->borderSize() == 0,
                      importance || std::string(f) == "box")
                << f;
            LocalRenderOptions o;
            o.tileSize = 5;
            o.threads = 1;
            auto res = renderLocal(*scene, o);
            Image img = res.accumulator.resolve();
            double sum = 0;
            for (float v : img.rgb) {
                if (exact) {
                    ASSERT_NEAR(v, 1.0f, 2e-6f) << f << " importance " << importance;
                }
                sum += v;
            }
            // Mitchell's sampled weights are within about 10% of +-1: the mean of 19*13*64 of
            // them has a standard deviation near 5e-3.
            EXPECT_NEAR(sum / double(img.rgb.size()), 1.0, exact ? 1e-6 : 0.025) << f;
            EXPECT_EQ(res.accumulator.totalSamples(), 19u * 13u * uint64_t(spp));
        }
}

}  // namespace
}  // namespace tessera
