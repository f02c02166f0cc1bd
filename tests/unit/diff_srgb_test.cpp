// `tessera diff` of an 8-bit PNG against a linear EXR compares in linear light: the PNG's
// sRGB values are decoded first, and the command says which file it converted.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "run_tessera.h"
#include "tessera/image.h"

namespace tessera {
namespace {

using testing::quoted;

// Values in [0, 1], so that the PNG holds the whole image (it clips above 1).
Image ramp() {
    Image img(64, 16);
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            float* p = img.at(x, y);
            p[0] = float(x) / float(img.width - 1);
            p[1] = float(y) / float(img.height - 1);
            p[2] = 0.5f * (p[0] + p[1]);
        }
    return img;
}

TEST(DiffSrgb, PngWrittenFromExrMatchesIt) {
    testing::ScratchDir dir;
    const Image img = ramp();
    const std::string exr = dir.file("ramp.exr"), png = dir.file("ramp.png");
    writeExr(exr, img);
    writePng(png, img);
    for (bool pngFirst : {true, false}) {
        const std::string args =
            pngFirst ? quoted(png) + " " + quoted(exr) : quoted(exr) + " " + quoted(png);
        testing::TesseraRun r = testing::runTesseraIn("diff " + args + " --json", dir);
        ASSERT_EQ(r.status, 0) << r.err;
        const auto j = nlohmann::json::parse(r.out);
        // 8-bit quantization alone: far below the error of reading sRGB values as linear.
        EXPECT_LT(j["relmse"].get<double>(), 1e-4) << r.out;
        EXPECT_LT(j["max_abs"].get<double>(), 0.01) << r.out;
        EXPECT_NE(r.err.find(png + " is 8-bit sRGB: converted to linear"), std::string::npos)
            << r.err;
        EXPECT_EQ(r.err.find("ramp.exr"), std::string::npos) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
}

TEST(DiffSrgb, TwoPngsAreBothConvertedInOneLine) {
    testing::ScratchDir dir;
    const std::string a = dir.file("a.png"), b = dir.file("b.png");
    writePng(a, ramp());
    writePng(b, ramp());
    testing::TesseraRun r =
        testing::runTesseraIn("diff " + quoted(a) + " " + quoted(b) + " --json", dir);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out)["relmse"].get<double>(), 0.0) << r.out;
    EXPECT_NE(r.err.find(a + " and " + b + " are 8-bit sRGB: converted to linear"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(DiffSrgb, ExrAgainstExrSaysNothing) {
    testing::ScratchDir dir;
    const std::string a = dir.file("a.exr");
    writeExr(a, ramp());
    testing::TesseraRun r = testing::runTesseraIn("diff " + quoted(a) + " " + quoted(a), dir);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(r.err, "");
}

}  // namespace
}  // namespace tessera
