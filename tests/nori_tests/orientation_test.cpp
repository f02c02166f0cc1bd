// Orientation against Nori's own images of its public scenes: today's Nori renders the EPFL
// Cornell box (epfl/pa4/cbox/cbox-distributed.xml, whose camera has a <scale value="-1,1,1"/>
// before its lookat) with the blue wall ("rightwall.obj", albedo 0.161 0.133 0.427) on the
// left of the image and the red one ("leftwall.obj") on the right. The 2015 course
// convention gives the mirror image.
#include <gtest/gtest.h>

#include <filesystem>

#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera {
namespace {

const std::string kScene =
    std::string(TESSERA_SHARED_DIR) + "/nori-scenes/epfl/pa4/cbox/cbox-distributed.xml";

// Mean of (blue - red) over a band of columns [x0, x1) of the middle rows.
double blueMinusRed(const Image& img, int x0, int x1) {
    double s = 0;
    int n = 0;
    for (int y = img.height / 4; y < 3 * img.height / 4; ++y)
        for (int x = x0; x < x1; ++x) {
            const float* p = img.at(x, y);
            s += double(p[2]) - double(p[0]);
            ++n;
        }
    return s / n;
}

struct Sides {
    double left, right;
};

Sides renderSides(CameraConvention convention) {
    ParseOptions po;
    po.cameraConvention = convention;
    po.integratorOverride = "direct_mis";
    po.sampleCountOverride = 4;
    po.widthOverride = 80;
    po.heightOverride = 60;
    auto scene = loadScene(kScene, po);
    LocalRenderOptions o;
    Image img = renderLocal(*scene, o).accumulator.resolve();
    // The outer eighths of the image are wall on both sides at this camera.
    return {blueMinusRed(img, 0, img.width / 8), blueMinusRed(img, img.width * 7 / 8, img.width)};
}

class NoriOrientation : public ::testing::Test {
protected:
    void SetUp() override {
        if (!std::filesystem::exists(kScene))
            GTEST_SKIP() << "Nori's public scenes are absent: " << kScene
                         << " not found (set TESSERA_SHARED_DIR)";
    }
};

TEST_F(NoriOrientation, TodaysNoriHasTheBlueWallOnTheLeft) {
    Sides s = renderSides(CameraConvention::Nori);
    EXPECT_GT(s.left, 0.05) << "left band should be blue";
    EXPECT_LT(s.right, -0.05) << "right band should be red";
}

TEST_F(NoriOrientation, Nori2015ConventionMirrorsIt) {
    Sides s = renderSides(CameraConvention::Nori2015);
    EXPECT_LT(s.left, -0.05) << "left band should be red";
    EXPECT_GT(s.right, 0.05) << "right band should be blue";
}

}  // namespace
}  // namespace tessera
