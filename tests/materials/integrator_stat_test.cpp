// Statistical checks of the path tracers (label `statistical`, fixed seeds).
//
// 1. Agreement on the project's Cornell box (mirror and glass spheres, scenes/cbox/cbox.xml):
//    for every pair of path_mats / path_ems / path_mis and every region of a 6 x 6 grid, the
//    mean luminance of camera rays through uniformly random points of the region is compared
//    with a two-sample z-test (i.i.d. samples, thousands per region). Overall significance
//    0.01, Šidák-corrected over all regions and pairs. The same test must reject direct_mis
//    (no indirect light) against path_mis, which shows that it has the power to fail.
// 2. maxDepth: path_mis with maxDepth 2 in the furnace gives emission + direct light, 1 + a.
// 3. On the shared Veach MIS scene, path_mis has a lower relMSE than path_mats and path_ems at
//    equal samples per pixel (reference: path_mis at many more samples, another seed).
//    Skipped with a message when the shared corpus is absent.
#include <gtest/gtest.h>

#include <boost/math/distributions/normal.hpp>
#include <filesystem>

#include "project_scene.h"
#include "tessera/image.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/nori_tests/hypothesis.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

struct RegionStats {
    std::vector<double> n, mean, m2;
};

// Luminance statistics of radiance over a grid of image regions; every sample is one camera
// ray through a uniformly random point of its region, so samples within a region are i.i.d.
RegionStats regionStats(const std::string& integrator, int grid, int samplesPerRegion,
                        uint64_t seed) {
    auto scene = testscenes::projectScene("cbox.xml", integrator, 48);
    const Camera& cam = *scene->camera();
    auto sampler = scene->sampler()->clone();
    RegionStats st;
    size_t cells = size_t(grid * grid);
    st.n.assign(cells, 0);
    st.mean.assign(cells, 0);
    st.m2.assign(cells, 0);
    float cw = float(cam.width()) / grid, ch = float(cam.height()) / grid;
    for (int gy = 0; gy < grid; ++gy)
        for (int gx = 0; gx < grid; ++gx) {
            size_t c = size_t(gy * grid + gx);
            for (int k = 0; k < samplesPerRegion; ++k) {
                sampler->startSample(seed, uint32_t(gx), uint32_t(gy), uint64_t(k));
                Point2f u = sampler->next2D();
                Point2f pos((float(gx) + u.x) * cw, (float(gy) + u.y) * ch);
                Ray3f ray;
                Color3f v = cam.sampleRay(ray, pos, sampler->next2D());
                v *= scene->integrator()->Li(*scene, *sampler, ray);
                double x = v.luminance();
                st.n[c] += 1;
                double d = x - st.mean[c];
                st.mean[c] += d / st.n[c];
                st.m2[c] += d * (x - st.mean[c]);
            }
        }
    return st;
}

// Number of regions where the two estimates differ at the Šidák-corrected level.
int rejectedRegions(const RegionStats& a, const RegionStats& b, double alpha, double* worstP) {
    boost::math::normal nd;
    int rejected = 0;
    *worstP = 1;
    for (size_t c = 0; c < a.n.size(); ++c) {
        double va = a.m2[c] / (a.n[c] - 1), vb = b.m2[c] / (b.n[c] - 1);
        double se = std::sqrt(va / a.n[c] + vb / b.n[c]);
        double z =
            se > 0 ? std::abs(a.mean[c] - b.mean[c]) / se : (a.mean[c] == b.mean[c] ? 0.0 : 1e9);
        double p = 2 * boost::math::cdf(boost::math::complement(nd, std::min(z, 1e6)));
        *worstP = std::min(*worstP, p);
        if (p < alpha) ++rejected;
    }
    return rejected;
}

constexpr int kGrid = 6;
constexpr int kSamples = 6000;

TEST(PathTracers, AgreeOnCornellBoxWithMirrorAndGlass) {
    const char* names[] = {"path_mats", "path_ems", "path_mis"};
    std::vector<RegionStats> st;
    for (int i = 0; i < 3; ++i) st.push_back(regionStats(names[i], kGrid, kSamples, 11 + i));
    double alpha = hypothesis::sidak(0.01, 3 * kGrid * kGrid);
    for (int i = 0; i < 3; ++i)
        for (int j = i + 1; j < 3; ++j) {
            double worst;
            int rej = rejectedRegions(st[i], st[j], alpha, &worst);
            EXPECT_EQ(rej, 0) << names[i] << " vs " << names[j] << ": " << rej
                              << " regions differ (smallest p " << worst << ", level " << alpha
                              << ")";
        }
}

TEST(PathTracers, AgreementTestDetectsMissingIndirectLight) {
    auto mis = regionStats("path_mis", kGrid, kSamples, 21);
    auto direct = regionStats("direct_mis", kGrid, kSamples, 22);
    double worst;
    int rej = rejectedRegions(mis, direct, hypothesis::sidak(0.01, kGrid * kGrid), &worst);
    EXPECT_GE(rej, kGrid * kGrid / 2) << "smallest p " << worst;
}

double furnaceMean(const std::string& integrator, float albedo, int n) {
    std::string xml = fmt::format(R"(<scene>
        <integrator type="{}"><integer name="maxDepth" value="2"/></integrator>
        <camera type="perspective"><integer name="width" value="4"/><integer name="height" value="4"/></camera>
        <mesh type="obj"><string name="filename" value="meshes/cube.obj"/>
          <bsdf type="diffuse"><color name="albedo" value="{}"/></bsdf>
          <emitter type="area"><color name="radiance" value="1"/></emitter></mesh></scene>)",
                                  integrator, albedo);
    auto obj =
        loadSceneString(xml, "furnace-maxdepth.xml", std::string(TESSERA_SCENES_DIR) + "/furnace");
    auto scene = std::static_pointer_cast<Scene>(obj);
    auto sampler = scene->sampler()->clone();
    double sum = 0;
    for (int k = 0; k < n; ++k) {
        sampler->startSample(5, 0, 0, uint64_t(k));
        Point2f u = sampler->next2D();
        Ray3f ray;
        Color3f v = scene->camera()->sampleRay(ray, Point2f(u.x * 4, u.y * 4), sampler->next2D());
        sum += (v * scene->integrator()->Li(*scene, *sampler, ray)).luminance();
    }
    return sum / n;
}

TEST(PathTracers, MaxDepthTwoIsDirectLighting) {
    // With BSDF sampling every sample is exactly 1 + a (the next hit always sees radiance 1);
    // emitter sampling is noisy, so allow 5 standard errors (sd < 1 here, n = 40000).
    for (const char* name : {"path_mats", "path_ems", "path_mis"}) {
        double m = furnaceMean(name, 0.8f, 40000);
        EXPECT_NEAR(m, 1.8, 5.0 / std::sqrt(40000.0)) << name;
    }
}

TEST(PathTracers, MisHasLowestErrorOnVeachScene) {
    std::string path =
        std::string(TESSERA_SHARED_DIR) + "/nori-scenes/epfl/pa5/veach_mi/veach_mis.xml";
    if (!std::filesystem::exists(path))
        GTEST_SKIP() << "shared Nori corpus absent (" << path << " not found)";
    auto render = [&](const std::string& integ, uint64_t spp, uint64_t seed) {
        ParseOptions po;
        po.integratorOverride = integ;
        po.widthOverride = 96;
        po.heightOverride = 64;
        auto scene = loadScene(path, po);
        LocalRenderOptions ro;
        ro.spp = spp;
        ro.seed = seed;
        ro.threads = 2;
        return renderLocal(*scene, ro).accumulator.resolve();
    };
    Image ref = render("path_mis", 256, 1000);
    double err[3];
    const char* names[] = {"path_mats", "path_ems", "path_mis"};
    for (int i = 0; i < 3; ++i) err[i] = compareImages(render(names[i], 8, 7), ref).relmse;
    EXPECT_LT(err[2], err[0]) << "path_mis " << err[2] << " vs path_mats " << err[0];
    EXPECT_LT(err[2], err[1]) << "path_mis " << err[2] << " vs path_ems " << err[1];
    std::printf(
        "relMSE at 8 spp vs 256-spp path_mis: path_mats %.4g, path_ems %.4g, path_mis %.4g\n",
        err[0], err[1], err[2]);
}

}  // namespace
}  // namespace tessera
