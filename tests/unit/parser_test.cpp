// Scene parser: every kind of error names the right line (and file), valid input loads.
#include "tessera/render/scene/parser.h"

#include <gtest/gtest.h>

#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::ScratchDir;
using testing::throwsSceneErrorAt;

constexpr const char* kTriangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

// A minimal valid scene: `cameraBody` starts at line 5, `extra` follows </camera> (which is
// line 5 when the camera body is empty).
std::string sceneWith(const std::string& cameraBody, const std::string& extra = "") {
    return "<?xml version=\"1.0\"?>\n"           // 1
           "<scene>\n"                           // 2
           "  <integrator type=\"normals\"/>\n"  // 3
           "  <camera type=\"perspective\">\n"   // 4
           + cameraBody +                        // 5...
           "  </camera>\n" + extra + "</scene>\n";
}

class ParserTest : public ::testing::Test {
protected:
    void SetUp() override { dir_.write("tri.obj", kTriangle); }
    std::shared_ptr<Object> load(const std::string& xml) {
        return loadSceneString(xml, "test.xml", dir_.path());
    }
    // Writes the scene to a file and loads it from there, so the file name is checked too.
    std::shared_ptr<Object> loadFile(const std::string& xml) {
        return loadSceneFile(dir_.write("scene.xml", xml));
    }
    ScratchDir dir_;
};

TEST_F(ParserTest, ValidSceneLoads) {
    auto obj = load(
        sceneWith("    <float name=\"fov\" value=\"45\"/>\n",
                  "  <mesh type=\"obj\"><string name=\"filename\" value=\"tri.obj\"/></mesh>\n"));
    ASSERT_EQ(obj->objectType(), ObjectType::Scene);
    auto scene = std::static_pointer_cast<Scene>(obj);
    EXPECT_EQ(scene->meshes().size(), 1u);
    EXPECT_EQ(scene->camera()->width(), 1280);
    EXPECT_EQ(scene->camera()->height(), 720);
    EXPECT_EQ(scene->sampler()->sampleCount(), 1u);
    EXPECT_EQ(scene->integrator()->pluginName(), "normals");
}

// A scene read for its facts (tessera submit) is checked as any other but gets no BVH.
TEST_F(ParserTest, FactsOnlyBuildsNoBvh) {
    const std::string xml =
        sceneWith("    <float name=\"fov\" value=\"45\"/>\n",
                  "  <mesh type=\"obj\"><string name=\"filename\" value=\"tri.obj\"/></mesh>\n");
    EXPECT_TRUE(std::static_pointer_cast<Scene>(load(xml))->traceable());
    ParseOptions facts;
    facts.factsOnly = true;
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "t.xml", dir_.path(), facts));
    EXPECT_FALSE(scene->traceable());
    EXPECT_EQ(scene->camera()->width(), 1280);
    EXPECT_EQ(scene->integrator()->pluginName(), "normals");
    // Its checks still run: a mesh that is not there is still the scene's error.
    const std::string missing = sceneWith(
        "", "  <mesh type=\"obj\"><string name=\"filename\" value=\"gone.obj\"/></mesh>\n");
    EXPECT_THROW(loadSceneString(missing, "t.xml", dir_.path(), facts), SceneError);
}

TEST_F(ParserTest, UnknownTag) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <flaot name=\"fov\" value=\"1\"/>\n")); }, 5,
                           "unknown tag <flaot>"));
}

TEST_F(ParserTest, UnknownPlugin) {
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                              // 6
                                "    <string name=\"filename\" value=\"tri.obj\"/>\n"  // 7
                                "    <bsdf type=\"velvet\"/>\n"                        // 8
                                "  </mesh>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 8, "unknown bsdf type \"velvet\""));
}

TEST_F(ParserTest, UnknownIntegratorNamesTheKnownOnes) {
    std::string xml = "<scene>\n  <integrator type=\"path_nonsense\"/>\n</scene>\n";
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 2, "known: "));
}

TEST_F(ParserTest, WrongPropertyType) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <integer name=\"fov\" value=\"30\"/>\n")); },
                           5, "has type integer, but float was expected"));
}

TEST_F(ParserTest, MissingRequiredProperty) {
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                              // 6
                                "    <string name=\"filename\" value=\"tri.obj\"/>\n"  // 7
                                "    <emitter type=\"area\"/>\n"                       // 8
                                "  </mesh>\n");
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(xml); }, 8, "missing required color property \"radiance\""));
}

TEST_F(ParserTest, BadNumber) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("\n    <float name=\"fov\" value=\"3O\"/>\n")); },
                           6, "\"3O\" is not a number"));
}

TEST_F(ParserTest, BadNumberInVector) {
    std::string xml = sceneWith(
        "    <transform name=\"toWorld\">\n"                                // 5
        "      <lookat origin=\"0,0,1\" target=\"0,0,0\" up=\"0,1,x\"/>\n"  // 6
        "    </transform>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 6, "\"x\" is not a number"));
}

TEST_F(ParserTest, WrongNumberOfComponents) {
    std::string xml = sceneWith("",
                                "  <emitter type=\"point\">\n"                    // 6
                                "    <point name=\"position\" value=\"1 2\"/>\n"  // 7
                                "    <color name=\"power\" value=\"1\"/>\n"
                                "  </emitter>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 7, "expected three numbers"));
}

TEST_F(ParserTest, BadInteger) {
    EXPECT_TRUE(throwsSceneErrorAt(
        [&] { load(sceneWith("    <integer name=\"width\" value=\"12.5\"/>\n")); }, 5,
        "is not an integer"));
}

TEST_F(ParserTest, NaNValue) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <float name=\"fov\" value=\"nan\"/>\n")); }, 5,
                           "not a finite float"));
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <float name=\"fov\" value=\"inf\"/>\n")); }, 5,
                           "not a finite float"));
}

TEST_F(ParserTest, OutOfRangeValueIsReportedAtItsLine) {
    EXPECT_TRUE(throwsSceneErrorAt(
        [&] { load(sceneWith("    <float name=\"fov\" value=\"190\"/>\n")); }, 5, "fov"));
}

TEST_F(ParserTest, MissingMeshFile) {
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                               // 6
                                "    <string name=\"filename\" value=\"nope.obj\"/>\n"  // 7
                                "  </mesh>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { loadFile(xml); }, 7, "cannot open mesh file \"nope.obj\"",
                                   dir_.file("scene.xml")));
}

TEST_F(ParserTest, MeshFileThatIsAFolder) {
    std::filesystem::create_directories(dir_.file("meshes"));
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                             // 6
                                "    <string name=\"filename\" value=\"meshes\"/>\n"  // 7
                                "  </mesh>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 7, "not a regular file"));
}

TEST_F(ParserTest, PointLightInsideAMeshRefused) {
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                              // 6
                                "    <string name=\"filename\" value=\"tri.obj\"/>\n"  // 7
                                "    <emitter type=\"point\"/>\n"                      // 8
                                "  </mesh>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 8, "cannot be nested inside a mesh"));
}

TEST_F(ParserTest, AreaLightOutsideAMeshRefused) {
    std::string xml = sceneWith(
        "", "  <emitter type=\"area\"><color name=\"radiance\" value=\"1\"/></emitter>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 6, "must be nested inside a mesh"));
}

TEST_F(ParserTest, TwoBsdfsRefused) {
    std::string xml = sceneWith("",
                                "  <mesh type=\"obj\">\n"                              // 6
                                "    <string name=\"filename\" value=\"tri.obj\"/>\n"  // 7
                                "    <bsdf type=\"diffuse\"/>\n"                       // 8
                                "    <bsdf type=\"mirror\"/>\n"                        // 9
                                "  </mesh>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 9, "only one bsdf"));
}

TEST_F(ParserTest, UnusedPropertyIsATypo) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <float name=\"fvo\" value=\"30\"/>\n")); }, 5,
                           "property \"fvo\" is not used by camera \"perspective\""));
}

TEST_F(ParserTest, DuplicateProperty) {
    EXPECT_TRUE(throwsSceneErrorAt(
        [&] {
            load(
                sceneWith("    <float name=\"fov\" value=\"30\"/>\n"
                          "    <float name=\"fov\" value=\"40\"/>\n"));
        },
        6, "set twice (first at line 5)"));
}

TEST_F(ParserTest, DoctypeRefused) {
    std::string xml = "<?xml version=\"1.0\"?>\n<!DOCTYPE scene [ <!ENTITY x \"y\"> ]>\n<scene/>\n";
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 2, "DOCTYPE"));
}

TEST_F(ParserTest, BlankLinesBeforeDeclarationAccepted) {
    std::string xml = "\n\n  \n" + sceneWith("    <float name=\"fov\" value=\"45\"/>\n");
    EXPECT_NO_THROW(load(xml));
    // Lines are still counted from the top of the file.
    std::string bad = "\n\n\n" + sceneWith("    <flaot name=\"fov\" value=\"45\"/>\n");
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(bad); }, 8, "unknown tag"));
}

TEST_F(ParserTest, ColumnIsReported) {
    try {
        load(sceneWith("      <flaot name=\"fov\" value=\"1\"/>\n"));
        FAIL() << "did not throw";
    } catch (const SceneError& e) {
        EXPECT_EQ(e.where().line, 5);
        EXPECT_EQ(e.where().column, 7);
        EXPECT_EQ(e.where().file, "test.xml");
        EXPECT_NE(std::string(e.what()).find("test.xml:5:7"), std::string::npos) << e.what();
    }
}

TEST_F(ParserTest, MalformedXml) {
    EXPECT_TRUE(throwsSceneErrorAt(
        [&] { load("<scene>\n  <camera type=\"perspective\">\n</scene>\n"); }, 3, "XML error"));
}

TEST_F(ParserTest, WrongRoot) {
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("\n<mesh type=\"obj\"/>\n"); }, 2, "root element"));
}

TEST_F(ParserTest, MissingTypeAttribute) {
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("<scene>\n  <integrator/>\n</scene>\n"); }, 2,
                                   "missing the attribute \"type\""));
}

TEST_F(ParserTest, TwoCamerasRefused) {
    std::string xml = sceneWith("", "  <camera type=\"perspective\"/>\n");  // 6
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(xml); }, 6, "more than one camera"));
}

TEST_F(ParserTest, MissingCameraRefused) {
    EXPECT_TRUE(throwsSceneErrorAt(
        [&] { load("<scene>\n  <integrator type=\"normals\"/>\n</scene>\n"); }, 1, "no camera"));
}

TEST_F(ParserTest, BadBoolean) {
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(sceneWith("    <boolean name=\"x\" value=\"yes\"/>\n")); }, 5,
                           "neither true nor false"));
}

TEST_F(ParserTest, IntegratorOverrideSkipsTheScenesIntegrator) {
    // The scene's own integrator type is unknown; the override must not even parse it.
    std::string xml =
        "<scene>\n  <integrator type=\"path_unknown\"><float name=\"q\" "
        "value=\"1\"/></integrator>\n"
        "  <camera type=\"perspective\"/>\n</scene>\n";
    ParseOptions opts;
    opts.integratorOverride = "normals";
    opts.sampleCountOverride = 3;
    auto obj = loadSceneString(xml, "t.xml", dir_.path(), opts);
    auto scene = std::static_pointer_cast<Scene>(obj);
    EXPECT_EQ(scene->integrator()->pluginName(), "normals");
    EXPECT_EQ(scene->sampler()->sampleCount(), 3u);
}

TEST_F(ParserTest, SamplerOverrideKeepsTheSampleCount) {
    // The scene's sampler type is unknown and has parameters of its own: only its sampleCount
    // carries over to the replacement.
    std::string xml =
        "<scene>\n  <integrator type=\"normals\"/><sampler type=\"stratified\"><integer "
        "name=\"sampleCount\" value=\"24\"/>"
        "<boolean name=\"jitter\" value=\"true\"/></sampler>\n"
        "  <camera type=\"perspective\"/>\n</scene>\n";
    ParseOptions opts;
    opts.samplerOverride = "sobol";
    auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "t.xml", dir_.path(), opts));
    EXPECT_EQ(scene->sampler()->pluginName(), "sobol");
    EXPECT_EQ(scene->sampler()->sampleCount(), 24u);
    // Without a sampler in the scene: sampleCount 1, as Nori's default; --spp still applies.
    opts.sampleCountOverride = 5;
    scene =
        std::static_pointer_cast<Scene>(loadSceneString(sceneWith(""), "t.xml", dir_.path(), opts));
    EXPECT_EQ(scene->sampler()->pluginName(), "sobol");
    EXPECT_EQ(scene->sampler()->sampleCount(), 5u);
    // A bad sampleCount is still the scene's error, with its line.
    std::string bad =
        "<scene>\n  <integrator type=\"normals\"/><sampler type=\"independent\">\n    <integer "
        "name=\"sampleCount\" value=\"x\"/>\n"
        "  </sampler>\n  <camera type=\"perspective\"/>\n</scene>\n";
    opts.sampleCountOverride = 0;
    EXPECT_TRUE(throwsSceneErrorAt([&] { loadSceneString(bad, "t.xml", dir_.path(), opts); }, 3,
                                   "not an integer"));
    opts.samplerOverride = "halton";
    try {
        loadSceneString(sceneWith(""), "t.xml", dir_.path(), opts);
        ADD_FAILURE() << "an unknown sampler was accepted";
    } catch (const std::exception& e) {
        EXPECT_NE(std::string(e.what()).find("unknown sampler \"halton\""), std::string::npos)
            << e.what();
    }
}

TEST_F(ParserTest, ResolutionOverride) {
    ParseOptions opts;
    opts.widthOverride = 40;
    opts.heightOverride = 30;
    auto scene = std::static_pointer_cast<Scene>(
        loadSceneString(sceneWith("    <integer name=\"width\" value=\"800\"/>\n"
                                  "    <integer name=\"height\" value=\"600\"/>\n"),
                        "t.xml", dir_.path(), opts));
    EXPECT_EQ(scene->camera()->width(), 40);
    EXPECT_EQ(scene->camera()->height(), 30);
    // Also when the scene relies on the defaults.
    scene =
        std::static_pointer_cast<Scene>(loadSceneString(sceneWith(""), "t.xml", dir_.path(), opts));
    EXPECT_EQ(scene->camera()->width(), 40);
    EXPECT_EQ(scene->camera()->height(), 30);
}

TEST_F(ParserTest, FileNamesResolveAgainstTheScenesFolder) {
    std::filesystem::create_directories(dir_.file("sub/meshes"));
    dir_.write("sub/meshes/t.obj", kTriangle);
    std::string xml = sceneWith(
        "", "  <mesh type=\"obj\"><string name=\"filename\" value=\"meshes/t.obj\"/></mesh>\n");
    std::string path = dir_.write("sub/s.xml", xml);
    EXPECT_NO_THROW(loadScene(path));
    auto files = listReferencedFiles(path);
    ASSERT_EQ(files.size(), 1u);
    EXPECT_EQ(std::filesystem::path(files[0]),
              std::filesystem::path(dir_.file("sub/meshes/t.obj")));
}

TEST_F(ParserTest, MissingSceneFile) {
    EXPECT_THROW(loadSceneFile(dir_.file("absent.xml")), SceneError);
}

}  // namespace
}  // namespace tessera
