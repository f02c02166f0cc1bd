// `tessera render` as a user sees it: one summary line, EXR with metadata, PNG beside it,
// --help, and a one-line reason with a nonzero exit status on bad input.
#include <gtest/gtest.h>

#include "run_tessera.h"
#include "tessera/file.h"
#include "tessera/image.h"
#include "test_util.h"

namespace tessera {
namespace {

using CliRun = testing::TesseraRun;

CliRun runTessera(const std::string& args, const testing::ScratchDir& dir) {
    return testing::runTesseraIn(args, dir);
}

size_t lines(const std::string& s) {
    size_t n = 0;
    for (char c : s) n += c == '\n';
    return n + (!s.empty() && s.back() != '\n');
}

const std::string kBox = std::string(TESSERA_SCENES_DIR) + "/cbox/cbox-diffuse.xml";

TEST(Cli, RenderWritesExrWithMetadataAndPng) {
    testing::ScratchDir dir;
    std::string exr = dir.file("sub/box.exr");
    CliRun r =
        runTessera("render \"" + kBox + "\" -o \"" + exr +
                       "\" --spp 2 --seed 9 --threads 2 --resolution 40x30 --integrator direct_ems",
                   dir);
    ASSERT_EQ(r.status, 0) << r.err;
    // The summary is the first line (further indented lines are details, e.g. the
    // convergence log's).
    ASSERT_GE(lines(r.out), 1u);
    std::string summary = r.out.substr(0, r.out.find('\n'));
    EXPECT_NE(summary.find("cbox-diffuse.xml: 40x30 2 spp direct_ems in "), std::string::npos)
        << r.out;
    for (size_t p = r.out.find('\n'); p != std::string::npos && p + 1 < r.out.size();
         p = r.out.find('\n', p + 1))
        EXPECT_EQ(r.out[p + 1], ' ') << "an unindented second line: " << r.out;
    EXPECT_NE(r.out.find("40x30"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("direct_ems"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("0 invalid samples"), std::string::npos) << r.out;
    Metadata meta;
    Image img = readExr(exr, &meta);
    EXPECT_EQ(img.width, 40);
    EXPECT_EQ(img.height, 30);
    EXPECT_EQ(meta["tessera.integrator"], "direct_ems");
    EXPECT_EQ(meta["tessera.spp"], "2");
    EXPECT_EQ(meta["tessera.seed"], "9");
    EXPECT_EQ(meta["tessera.invalidSamples"], "0");
    EXPECT_FALSE(meta["tessera.version"].empty());
    EXPECT_FALSE(meta["tessera.renderSeconds"].empty());
    EXPECT_GT(std::filesystem::file_size(dir.file("sub/box.png")), 100u);
    double sum = 0;
    for (float v : img.rgb) sum += v;
    EXPECT_GT(sum, 0.0);
}

TEST(Cli, DefaultOutputNameComesFromTheScene) {
    testing::ScratchDir dir;
    std::string cmd = "cd \"" + dir.path() + "\" && \"" + TESSERA_BIN + "\" render \"" + kBox +
                      "\" --spp 1 --resolution 8x8 >/dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    EXPECT_TRUE(std::filesystem::exists(dir.file("cbox-diffuse.exr")));
    EXPECT_TRUE(std::filesystem::exists(dir.file("cbox-diffuse.png")));
}

TEST(Cli, Help) {
    testing::ScratchDir dir;
    CliRun r = runTessera("--help", dir);
    EXPECT_EQ(r.status, 0);
    EXPECT_NE(r.out.find("render"), std::string::npos);
    r = runTessera("render --help", dir);
    EXPECT_EQ(r.status, 0);
    EXPECT_NE(r.out.find("--integrator"), std::string::npos);
    EXPECT_NE(r.out.find("--resolution"), std::string::npos);
}

TEST(Cli, BadInputGivesOneLineAndNonzeroStatus) {
    testing::ScratchDir dir;
    std::string bad =
        dir.write("bad.xml",
                  "<scene>\n  <integrator type=\"normals\"/>\n  <camera type=\"perspective\">\n"
                  "    <float name=\"fvo\" value=\"3\"/>\n  </camera>\n</scene>\n");
    std::string args[] = {
        "render \"" + bad + "\" -o \"" + dir.file("o.exr") + "\"",  // scene error
        "render \"" + dir.file("absent.xml") + "\"",                // missing file
        "render \"" + kBox + "\" --spp many",                       // bad option value
        "render \"" + kBox + "\" --resolution 10",                  // bad resolution
        "render \"" + kBox + "\" --integrator nonesuch -o \"" + dir.file("o.exr") + "\"",
        "render",      // missing argument
        "frobnicate",  // unknown command
    };
    for (const std::string& a : args) {
        CliRun r = runTessera(a, dir);
        EXPECT_NE(r.status, 0) << a;
        EXPECT_EQ(lines(r.err), 1u) << a << ": " << r.err;
        EXPECT_EQ(r.err.rfind("tessera: error: ", 0), 0u) << a << ": " << r.err;
    }
    // A value that must be positive says so in a few words (CLI11's own check printed a
    // range ending in a 309-digit number).
    for (const std::string& a :
         {"render \"" + kBox + "\" --tile 0", "submit \"" + kBox + "\" --tile 0",
          "submit \"" + kBox + "\" --target-error 0"}) {
        CliRun r = runTessera(a, dir);
        EXPECT_EQ(r.status, 2) << a;
        EXPECT_LT(r.err.size(), 120u) << a << ": " << r.err;
    }
    CliRun r = runTessera(args[0], dir);
    EXPECT_NE(r.err.find("bad.xml:4:5"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("fvo"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("o.exr")));
}

// An integrator that trains says how long it trained, in its summary, its EXR header and its
// log's header.
TEST(Cli, GuidedRenderReportsItsTraining) {
    testing::ScratchDir dir;
    std::string exr = dir.file("guided.exr");
    CliRun r = runTessera("render \"" + kBox + "\" -o \"" + exr +
                              "\" --spp 32 --threads 2 --resolution 32x32 --integrator path_guided",
                          dir);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("  training: "), std::string::npos) << r.out;
    EXPECT_NE(r.err.find("training: iteration 2 (2 spp)"), std::string::npos) << r.err;
    Metadata meta;
    readExr(exr, &meta);
    EXPECT_EQ(meta["tessera.integrator"], "path_guided");
    EXPECT_FALSE(meta["tessera.trainingSeconds"].empty());
    std::string log = readWholeFile(dir.file("guided.convergence.csv")).value_or("");
    EXPECT_NE(log.find("# training_seconds="), std::string::npos) << log;
}

}  // namespace
}  // namespace tessera
