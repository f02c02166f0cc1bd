// The filters' math without the renderer (tessera/filter_shape.h) is the renderer's: the same
// weights, defaults, borders and bounds, so that the coordinator's reading of a scene's filter
// expects of a tile what the worker's render of it makes.
#include "tessera/filter_shape.h"

#include <gtest/gtest.h>

#include "tessera/render/camera/camera.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

std::shared_ptr<ReconstructionFilter> rendererFilter(
    const std::string& type, const std::vector<std::pair<const char*, float>>& ps) {
    PropertyList p;
    for (auto [name, v] : ps) p.setFloat(name, v);
    auto obj = ObjectFactory::create("rfilter/" + type, p);
    obj->activate();
    return std::static_pointer_cast<ReconstructionFilter>(obj);
}

// The bounds as the client computed them from the renderer's own filter before the math was
// shared: a sweep of eval over the support.
FilterBounds sweptBounds(const ReconstructionFilter& f) {
    float lo = 0, hi = 0;
    const float r = f.radius();
    for (int i = 0; i <= 4096; ++i) {
        float v = f.eval(-r + 2 * r * float(i) / 4096);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    hi = std::max(hi, f.eval(0));
    return {f.borderSize(), std::min(0.0f, lo * hi), std::max(hi * hi, lo * lo)};
}

TEST(FilterShape, WeightsDefaultsAndBoundsAreTheRenderers) {
    const std::vector<std::pair<std::string, std::vector<std::pair<const char*, float>>>> cases = {
        {"box", {}},      {"box", {{"radius", 1.0f}}},
        {"tent", {}},     {"tent", {{"radius", 2.5f}}},
        {"gaussian", {}}, {"gaussian", {{"radius", 3.0f}, {"stddev", 1.25f}}},
        {"mitchell", {}}, {"mitchell", {{"radius", 1.5f}, {"B", 0.0f}, {"C", 0.5f}}},
    };
    for (const auto& [type, params] : cases) {
        auto f = rendererFilter(type, params);
        std::optional<FilterType> t = filterTypeNamed(type);
        ASSERT_TRUE(t) << type;
        FilterShape s = defaultFilterShape(*t);
        for (auto [name, v] : params) *filterParameter(s, name) = v;
        EXPECT_EQ(f->shape().radius, s.radius) << type;
        for (float x = -s.radius - 0.25f; x <= s.radius + 0.25f; x += 0.0625f)
            EXPECT_EQ(f->eval(x), filterWeight(s, x)) << type << " at " << x;
        const FilterBounds want = sweptBounds(*f), got = filterBounds(s);
        EXPECT_EQ(got.border, want.border) << type;
        EXPECT_EQ(got.weightMin, want.weightMin) << type;
        EXPECT_EQ(got.weightMax, want.weightMax) << type;
    }
    // Only Mitchell's cubic has negative lobes.
    EXPECT_LT(filterBounds(defaultFilterShape(FilterType::Mitchell)).weightMin, 0.0f);
    EXPECT_EQ(filterBounds(defaultFilterShape(FilterType::Gaussian)).weightMin, 0.0f);
}

TEST(FilterShape, ACameraWithoutAnRfilterUsesTheDefault) {
    const std::string xml =
        "<scene><integrator type=\"normals\"/><camera type=\"perspective\"/></scene>";
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "c.xml", "."));
    const FilterShape& s = scene->camera()->filter()->shape();
    const FilterShape d = cameraDefaultFilter();
    EXPECT_EQ(s.type, d.type);
    EXPECT_EQ(s.radius, d.radius);
    EXPECT_EQ(s.stddev, d.stddev);
    EXPECT_EQ(d.type, FilterType::Gaussian);
    EXPECT_EQ(d.radius, 2.0f);
    EXPECT_EQ(d.stddev, 0.5f);
}

TEST(FilterShape, ParametersAndProblems) {
    EXPECT_EQ(filterTypeNames(), "box, gaussian, mitchell, tent");
    EXPECT_FALSE(filterTypeNamed("lanczos"));
    FilterShape box = defaultFilterShape(FilterType::Box);
    EXPECT_EQ(filterParameter(box, "stddev"), nullptr);
    EXPECT_EQ(filterParameter(box, "radius"), &box.radius);
    box.radius = 0;
    ASSERT_TRUE(filterProblem(box));
    EXPECT_EQ(filterProblem(box)->parameter, "radius");
    box.radius = 16.5f;
    EXPECT_TRUE(filterProblem(box));
    box.radius = 16;
    EXPECT_FALSE(filterProblem(box));
    FilterShape g = defaultFilterShape(FilterType::Gaussian);
    g.stddev = 0;
    ASSERT_TRUE(filterProblem(g));
    EXPECT_EQ(filterProblem(g)->parameter, "stddev");
}

}  // namespace
}  // namespace tessera
