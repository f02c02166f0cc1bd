// Filter importance sampling converges to the image splatting does (label `statistical`): on
// the diffuse Cornell box at 32x32 (av: bounded values, so that the renders' own noise, taken
// from their halves, is not heavy-tailed; Nori's Gaussian), an importance-sampled render
// differs from a splatted reference by the two renders' own noise and nothing more. The same
// comparison against a wider Gaussian's image shows the check can fail.
#include <gtest/gtest.h>

#include <cstdio>

#include "small_scene.h"

using namespace tessera;
using namespace testscenes;

namespace {

// cbox-diffuse.xml with `rfilter` in its camera.
std::shared_ptr<Scene> boxWithFilter(const std::string& rfilter) {
    std::string dir = std::string(TESSERA_SCENES_DIR) + "/cbox";
    std::string xml = readText(dir + "/cbox-diffuse.xml");
    for (const char* k : {"width", "height"}) {
        std::string from = std::string("name=\"") + k + "\" value=\"256\"";
        xml.replace(xml.find(from), from.size(), std::string("name=\"") + k + "\" value=\"32\"");
    }
    const std::string cam = "<camera type=\"perspective\">";
    xml.insert(xml.find(cam) + cam.size(), rfilter);
    ParseOptions po;
    po.integratorOverride = "av";
    return std::static_pointer_cast<Scene>(loadSceneString(xml, "cbox-diffuse.xml", dir, po));
}

TEST(FilmImportance, ConvergesToTheSplattedImage) {
    Reference splat = renderReference(*boxWithFilter(""), 16384);
    Reference sampled =
        renderReference(*boxWithFilter("<rfilter type=\"gaussian\"><boolean name=\"importance\" "
                                       "value=\"true\"/></rfilter>"),
                        4096);
    // A wider Gaussian: another image.
    Reference wide = renderReference(
        *boxWithFilter("<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"0.7\"/>"
                       "</rfilter>"),
        4096);
    // Independent noise adds: what the two differ by beyond it is bias.
    const double noise = sampled.selfRelMSE + splat.selfRelMSE;
    const double apart = compareImages(sampled.image, splat.image).relmse;
    std::printf(
        "importance vs splat: relMSE %.4g, their noise %.4g (importance %.4g at 4096 "
        "spp, splat %.4g at 16384)\n",
        apart, noise, sampled.selfRelMSE, splat.selfRelMSE);
    EXPECT_NEAR(apart / noise, 1.0, 0.25);
    const double wideApart = compareImages(wide.image, splat.image).relmse;
    const double wideNoise = wide.selfRelMSE + splat.selfRelMSE;
    std::printf("wider Gaussian vs splat: relMSE %.4g, their noise %.4g\n", wideApart, wideNoise);
    EXPECT_GT(wideApart / wideNoise, 2.0);
}

}  // namespace
