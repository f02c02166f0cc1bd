// `tessera report` draws its plot itself: with no Python on PATH it writes convergence.svg
// (well-formed XML with a curve per log, the slope −1 guide, a legend and tick labels) and
// convergence.png of the same size, whose pixels show each curve where the SVG puts it.
#include <gtest/gtest.h>
#include <png.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <pugixml.hpp>
#include <sstream>
#include <vector>

#include "run_tessera.h"
#include "tessera/convergence.h"

namespace tessera {
namespace {

using testing::quoted;

// A log of 6 passes whose error falls as 1/t from `e0`: the true error, or only the estimate.
std::string writeLog(const testing::ScratchDir& dir, const std::string& label, double e0,
                     bool trueError) {
    ConvergenceMeta m;
    m.label = label;
    m.integrator = "path_mis";
    m.scene = "box.xml";
    const std::string path = dir.file(label + ".convergence.csv");
    ConvergenceLogWriter w(path, m);
    for (int i = 0; i < 6; ++i) {
        ConvergenceRecord r;
        r.pass = uint64_t(i);
        r.seconds = 0.05 * std::pow(2.0, i);
        r.cpuSeconds = 2 * r.seconds;
        r.spp = 4.0 * (i + 1);
        r.estRelMSE = e0 * 0.05 / r.seconds;
        if (trueError) r.relMSE = r.estRelMSE * 1.1;
        w.append(r);
    }
    return path;
}

struct Rgb8 {
    int w = 0, h = 0;
    std::vector<unsigned char> px;
    const unsigned char* at(int x, int y) const { return &px[(size_t(y) * w + x) * 3]; }
};

Rgb8 readPng(const std::string& path) {
    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    Rgb8 out;
    if (!png_image_begin_read_from_file(&img, path.c_str())) return out;
    img.format = PNG_FORMAT_RGB;
    out.px.resize(PNG_IMAGE_SIZE(img));
    if (!png_image_finish_read(&img, nullptr, out.px.data(), 0, nullptr)) return {};
    out.w = int(img.width);
    out.h = int(img.height);
    return out;
}

std::vector<std::pair<double, double>> pointsOf(const pugi::xml_node& polyline) {
    std::vector<std::pair<double, double>> pts;
    std::istringstream in(polyline.attribute("points").as_string());
    std::string xy;
    while (in >> xy) {
        size_t comma = xy.find(',');
        pts.push_back({std::stod(xy.substr(0, comma)), std::stod(xy.substr(comma + 1))});
    }
    return pts;
}

TEST(ReportPlot, DrawsSvgAndPngWithoutPython) {
    testing::ScratchDir dir;
    const std::string fast = writeLog(dir, "fast", 0.01, true);
    const std::string slow = writeLog(dir, "slow", 1.0, false);
    // Nothing on PATH: no python, no shell tools; the report must not need them.
    std::filesystem::create_directories(dir.file("empty-path"));
    const std::string out = dir.file("report");
    testing::TesseraRun r =
        testing::runTesseraIn("report " + quoted(fast) + " " + quoted(slow) + " -o " + quoted(out),
                              dir, "PATH=" + dir.file("empty-path"));
    ASSERT_EQ(r.status, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("plot: "), std::string::npos) << r.out;

    pugi::xml_document doc;
    const std::string svgPath = out + "/convergence.svg";
    ASSERT_TRUE(doc.load_file(svgPath.c_str())) << "not XML: " << svgPath;
    pugi::xml_node svg = doc.child("svg");
    ASSERT_TRUE(svg);
    const int w = svg.attribute("width").as_int(), h = svg.attribute("height").as_int();
    EXPECT_EQ(w, 640);
    EXPECT_EQ(h, 460);
    pugi::xpath_node_set curves = doc.select_nodes("//polyline[@class='curve']");
    ASSERT_EQ(curves.size(), 2u);
    EXPECT_TRUE(doc.select_node("//polyline[@class='guide']"));
    std::vector<std::string> legend;
    for (auto t : doc.select_nodes("//g[@class='legend']/text"))
        legend.push_back(t.node().text().as_string());
    EXPECT_EQ(legend, (std::vector<std::string>{"fast", "slow (estimated)", "slope \u22121"}));
    // The estimate is dashed, the true error solid.
    EXPECT_FALSE(curves[0].node().attribute("stroke-dasharray"));
    EXPECT_TRUE(curves[1].node().attribute("stroke-dasharray"));
    // Tick labels as powers of ten on both axes (a decade and more on each).
    EXPECT_GE(doc.select_nodes("//text[tspan]").size(), 4u);

    const Rgb8 png = readPng(out + "/convergence.png");
    ASSERT_EQ(png.w, w);
    ASSERT_EQ(png.h, h);
    const unsigned char* corner = png.at(2, 2);
    EXPECT_TRUE(corner[0] == 255 && corner[1] == 255 && corner[2] == 255);
    for (auto c : curves) {
        const std::string stroke = c.node().attribute("stroke").as_string();
        ASSERT_EQ(stroke.size(), 7u);
        const long rgb = std::strtol(stroke.c_str() + 1, nullptr, 16);
        const int want[3] = {int(rgb >> 16) & 255, int(rgb >> 8) & 255, int(rgb) & 255};
        const auto pts = pointsOf(c.node());
        ASSERT_EQ(pts.size(), 6u);
        // Each point's marker, and the middle of each segment, in the curve's colour.
        for (size_t i = 0; i < pts.size(); ++i) {
            std::vector<std::pair<double, double>> at = {pts[i]};
            if (i + 1 < pts.size() && !c.node().attribute("stroke-dasharray"))
                at.push_back({0.5 * (pts[i].first + pts[i + 1].first),
                              0.5 * (pts[i].second + pts[i + 1].second)});
            for (auto [x, y] : at) {
                const unsigned char* p = png.at(int(x), int(y));
                for (int k = 0; k < 3; ++k)
                    EXPECT_NEAR(int(p[k]), want[k], 40)
                        << stroke << " at " << x << "," << y << " channel " << k;
            }
        }
    }
}

// An estimate its log marks unreliable is a ring, not a dot; a curve that trained before its
// first pass (path_guided) gets a dotted line where training ended; the legend says both.
TEST(ReportPlot, MarksUnreliableEstimatesAndTheEndOfTraining) {
    testing::ScratchDir dir;
    ConvergenceMeta m;
    m.label = "guided";
    m.integrator = "path_guided";
    m.trainingSeconds = 0.04;
    const std::string path = dir.file("guided.convergence.csv");
    {
        ConvergenceLogWriter w(path, m);
        for (int i = 0; i < 6; ++i) {
            ConvergenceRecord r;
            r.pass = uint64_t(i);
            r.seconds = 0.05 * std::pow(2.0, i);
            r.spp = 4.0 * (i + 1);
            r.estRelMSE = 0.01 / r.seconds;
            r.estReliable = i < 3 ? 0 : 1;
            w.append(r);
        }
    }
    const std::string out = dir.file("report");
    testing::TesseraRun r =
        testing::runTesseraIn("report " + quoted(path) + " -o " + quoted(out), dir);
    ASSERT_EQ(r.status, 0) << r.out << r.err;
    pugi::xml_document doc;
    ASSERT_TRUE(doc.load_file((out + "/convergence.svg").c_str()));
    std::vector<std::string> legend;
    for (auto t : doc.select_nodes("//g[@class='legend']/text"))
        legend.push_back(t.node().text().as_string());
    EXPECT_EQ(legend, (std::vector<std::string>{"guided (estimated)", "slope \u22121",
                                                "estimate not reliable", "end of training"}));
    const auto curve = pointsOf(doc.select_node("//polyline[@class='curve']").node());
    ASSERT_EQ(curve.size(), 6u);
    const auto training = pointsOf(doc.select_node("//polyline[@class='training']").node());
    ASSERT_EQ(training.size(), 2u);
    EXPECT_LT(training[0].first, curve[0].first);  // training ends before the first pass
    // The PNG: the first three markers are white at their centre, the last three are not.
    const Rgb8 png = readPng(out + "/convergence.png");
    ASSERT_GT(png.w, 0);
    for (size_t i = 0; i < curve.size(); ++i) {
        const unsigned char* p = png.at(int(curve[i].first), int(curve[i].second));
        const bool white = p[0] > 230 && p[1] > 230 && p[2] > 230;
        EXPECT_EQ(white, i < 3) << "marker " << i << ": " << int(p[0]) << " " << int(p[1]) << " "
                                << int(p[2]);
    }
}

TEST(ReportPlot, NoPlotWritesNeither) {
    testing::ScratchDir dir;
    const std::string log = writeLog(dir, "fast", 0.01, true);
    const std::string out = dir.file("report");
    testing::TesseraRun r =
        testing::runTesseraIn("report " + quoted(log) + " --no-plot -o " + quoted(out), dir);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out + "/convergence.svg"));
    EXPECT_FALSE(std::filesystem::exists(out + "/convergence.png"));
}

}  // namespace
}  // namespace tessera
