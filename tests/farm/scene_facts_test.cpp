// A job's filter facts (each unit's tile region, the sign of its values) come from the scene
// file the coordinator holds, never from the client's word alone: the light reader of the
// scene's filter, and over raw gRPC what a hostile worker or client can no longer do with a
// spec that has no facts or wrong ones.
#include "scene_facts.h"

#include <gtest/gtest.h>

#include "guide_training.h"
#include "hostile_fixture.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

std::string read(const std::string& xml, FilterShape* out) {
    return readSceneFilter(xml, "scenes/a.xml", out);
}

std::string camera(const std::string& inside) {
    return "<?xml version=\"1.0\"?>\n<scene>\n  <integrator type=\"normals\"/>\n"
           "  <camera type=\"perspective\">\n" +
           inside + "  </camera>\n</scene>\n";
}

// The integrator and its numbers, for a path_guided job's training (guide_training.h).
TEST(SceneIntegrator, TheTypeAndItsNumbersWithTheirLines) {
    SceneIntegrator in;
    ASSERT_EQ(readSceneIntegrator("<scene>\n  <integrator type=\"path_guided\">\n"
                                  "    <integer name=\"trainingSpp\" value=\"2\"/>\n"
                                  "    <float name=\"trainingBudget\" value=\"0.25\"/>\n"
                                  "    <boolean name=\"learnFraction\" value=\"false\"/>\n"
                                  "  </integrator>\n</scene>\n",
                                  "a.xml", &in),
              "");
    EXPECT_EQ(in.type, "path_guided");
    ASSERT_EQ(in.numbers.size(), 2u);
    EXPECT_EQ(in.numbers[0].name, "trainingSpp");
    EXPECT_EQ(in.numbers[0].value, 2.0);
    EXPECT_EQ(in.numbers[0].line, 3);
    EXPECT_EQ(in.numbers[1].value, 0.25);
    ASSERT_EQ(readSceneIntegrator("<scene/>", "a.xml", &in), "");
    EXPECT_EQ(in.type, "");
}

TEST(SceneIntegrator, BadNumbersAreRefusedWithTheirLine) {
    SceneIntegrator in;
    EXPECT_EQ(readSceneIntegrator("<scene>\n<integrator type=\"path_guided\">\n<integer "
                                  "name=\"trainingSpp\" value=\"1.5\"/>\n</integrator></scene>",
                                  "a.xml", &in),
              "a.xml:3: <integer>: \"1.5\" is not a whole number");
    EXPECT_EQ(readSceneIntegrator("<scene>\n<integrator type=\"path_guided\">\n<float "
                                  "name=\"a\" value=\"1\"/>\n<float name=\"a\" value=\"2\"/>"
                                  "</integrator></scene>",
                                  "a.xml", &in),
              "a.xml:4: property \"a\" is set twice (first at line 3)");
}

TEST(SceneIntegrator, GuideFactsOnlyForPathGuided) {
    SceneIntegrator in;
    in.type = "path_mis";
    std::optional<v1::GuideFacts> f;
    EXPECT_EQ(guideFactsOf(in, "", "a.xml", &f), "");
    EXPECT_FALSE(f);
    // An override to path_guided takes its defaults, whatever the scene's integrator sets.
    in.numbers.push_back({"trainingSpp", 8, 3});
    EXPECT_EQ(guideFactsOf(in, "path_guided", "a.xml", &f), "");
    ASSERT_TRUE(f);
    EXPECT_EQ(f->training_spp(), 1u);
    EXPECT_EQ(f->training_budget(), 0.125f);
    in.type = "path_guided";
    EXPECT_EQ(guideFactsOf(in, "", "a.xml", &f), "");
    ASSERT_TRUE(f);
    EXPECT_EQ(f->training_spp(), 8u);
    in.numbers.push_back({"guideKiB", 1, 4});
    EXPECT_NE(guideFactsOf(in, "", "a.xml", &f)
                  .find("a.xml:4: integrator path_guided: property "
                        "\"guideKiB\""),
              std::string::npos);
    // And a scene overridden away from path_guided trains nothing.
    EXPECT_EQ(guideFactsOf(in, "path_mis", "a.xml", &f), "");
    EXPECT_FALSE(f);
}

TEST(SceneFilter, TheCamerasFilterWithItsParameters) {
    FilterShape s;
    ASSERT_EQ(read(camera("<rfilter type=\"box\"/>\n"), &s), "");
    EXPECT_EQ(s.type, FilterType::Box);
    EXPECT_EQ(s.radius, 0.5f);
    ASSERT_EQ(read(camera("<rfilter type=\"tent\"><float name=\"radius\" value=\" 2.5 \"/>"
                          "</rfilter>\n"),
                   &s),
              "");
    EXPECT_EQ(s.type, FilterType::Tent);
    EXPECT_EQ(s.radius, 2.5f);
    ASSERT_EQ(read(camera("<rfilter type=\"gaussian\"><float name=\"stddev\" value=\"1.5\"/>"
                          "<float name=\"radius\" value=\"3\"/></rfilter>\n"),
                   &s),
              "");
    EXPECT_EQ(s.type, FilterType::Gaussian);
    EXPECT_EQ(s.radius, 3.0f);
    EXPECT_EQ(s.stddev, 1.5f);
    ASSERT_EQ(read(camera("<rfilter type=\"mitchell\"><float name=\"B\" value=\"0\"/>"
                          "<float name=\"C\" value=\"0.5\"/></rfilter>\n"),
                   &s),
              "");
    EXPECT_EQ(s.type, FilterType::Mitchell);
    EXPECT_EQ(s.radius, 2.0f);
    EXPECT_EQ(s.mitchellB, 0.0f);
    EXPECT_EQ(s.mitchellC, 0.5f);
    // Filter importance sampling, for any type: no border, the sampler's weights.
    ASSERT_EQ(read(camera("<rfilter type=\"gaussian\"><boolean name=\"importance\" "
                          "value=\"true\"/></rfilter>\n"),
                   &s),
              "");
    EXPECT_TRUE(s.importance);
    EXPECT_EQ(s.type, FilterType::Gaussian);
    const v1::FilterFacts fis = filterFactsOf(s);
    EXPECT_TRUE(fis.importance());
    EXPECT_EQ(fis.border(), 0);
    EXPECT_GT(fis.weight_min(), 0.5f);
    EXPECT_LT(fis.weight_max(), 1.1f);
    ASSERT_EQ(read(camera("<rfilter type=\"mitchell\"><boolean name=\"importance\" "
                          "value=\"false\"/></rfilter>\n"),
                   &s),
              "");
    EXPECT_FALSE(s.importance);
    EXPECT_EQ(filterFactsOf(s).border(), 2);
    // What a filter does not use is the workers' parse to report, with its line.
    ASSERT_EQ(read(camera("<rfilter type=\"box\"><float name=\"stddev\" value=\"x\"/>"
                          "<flaot/></rfilter>\n"),
                   &s),
              "");
    EXPECT_EQ(s.type, FilterType::Box);
}

// As the renderer: Nori's Gaussian (radius 2, stddev 0.5) without an rfilter; a scene
// without a camera (which no worker renders) gets the same.
TEST(SceneFilter, WithoutAnRfilterTheDefaultGaussian) {
    for (const std::string& xml : {camera(""), std::string("<scene/>"),
                                   std::string("\n\n  <scene><mesh type=\"obj\"/></scene>")}) {
        FilterShape s;
        s.type = FilterType::Box;
        ASSERT_EQ(read(xml, &s), "") << xml;
        EXPECT_EQ(s.type, FilterType::Gaussian);
        EXPECT_EQ(s.radius, 2.0f);
        EXPECT_EQ(s.stddev, 0.5f);
    }
    const v1::FilterFacts f = filterFactsOf(cameraDefaultFilter());
    EXPECT_EQ(f.border(), 2);
    EXPECT_EQ(f.weight_min(), 0.0f);
    EXPECT_GT(f.weight_max(), 0.99f);
    EXPECT_LE(f.weight_max(), 1.0f);
}

TEST(SceneFilter, WhatItCannotReadIsRefusedWithFileAndLine) {
    struct Case {
        std::string xml, want;
    } cases[] = {
        {"", "scenes/a.xml:1: the file is empty"},
        {"this is not XML\n", "scenes/a.xml:2: XML error: No document element found"},
        {"<scene>\n<camera type=\"perspective\">\n</scene>\n", "scenes/a.xml:3: XML error"},
        {"<nori/>", "scenes/a.xml:1: the root element must be <scene>, not <nori>"},
        {"<scene/>\n<scene/>", "scenes/a.xml:2: more than one root element"},
        {camera("<rfilter type=\"lanczos\"/>\n"),
         "scenes/a.xml:5: unknown rfilter type \"lanczos\" (known: box, gaussian, mitchell, "
         "tent)"},
        {camera("<rfilter/>\n"), "scenes/a.xml:5: <rfilter> is missing the attribute \"type\""},
        {camera("<rfilter type=\"box\">\n<float name=\"radius\" value=\"wide\"/></rfilter>\n"),
         "scenes/a.xml:6: <float>: \"wide\" is not a number"},
        {camera("<rfilter type=\"box\">\n<float name=\"radius\" value=\"1 2\"/></rfilter>\n"),
         "scenes/a.xml:6: <float>: expected one number"},
        {camera("<rfilter type=\"box\">\n<float name=\"radius\" value=\"inf\"/></rfilter>\n"),
         "scenes/a.xml:6: <float>: \"inf\" is not a finite float"},
        {camera("<rfilter type=\"box\">\n<integer name=\"radius\" value=\"2\"/></rfilter>\n"),
         "scenes/a.xml:6: property \"radius\" has type integer, but float was expected"},
        {camera("<rfilter type=\"box\">\n<float name=\"radius\" value=\"1\"/>\n"
                "<float name=\"radius\" value=\"2\"/></rfilter>\n"),
         "scenes/a.xml:7: property \"radius\" is set twice (first at line 6)"},
        {camera("<rfilter type=\"tent\">\n<float name=\"radius\" value=\"-1\"/></rfilter>\n"),
         "scenes/a.xml:6: property \"radius\": must lie in (0, 16] pixels"},
        {camera("<rfilter type=\"gaussian\">\n<float name=\"stddev\" value=\"0\"/></rfilter>\n"),
         "scenes/a.xml:6: property \"stddev\": must be positive"},
        {camera("<rfilter type=\"box\">\n<boolean name=\"importance\" value=\"yes\"/></rfilter>\n"),
         "scenes/a.xml:6: <boolean>: \"yes\" is neither true nor false"},
        {camera("<rfilter type=\"box\">\n<float name=\"importance\" value=\"1\"/></rfilter>\n"),
         "scenes/a.xml:6: property \"importance\" has type float, but boolean was expected"},
        {camera("<rfilter type=\"box\">\n<boolean name=\"importance\" value=\"true\"/>\n"
                "<boolean name=\"importance\" value=\"false\"/></rfilter>\n"),
         "scenes/a.xml:7: property \"importance\" is set twice (first at line 6)"},
    };
    for (const Case& c : cases) {
        FilterShape s;
        const std::string got = read(c.xml, &s);
        EXPECT_EQ(got.substr(0, c.want.size()), c.want) << c.xml;
    }
}

// A raw submission without filter facts, from a hostile client, and its worst tiles.
class SceneFactsTest : public HostileTest {
protected:
    // A spec of `scene` without the client's filter facts.
    v1::JobSpec rawSpec(const std::string& scene, uint64_t spp = 4) {
        v1::JobSpec s = spec(spp, -1);
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(upload(scene));
        return s;
    }
};

// The first tile merged used to fix the tile's region: a border-less one from a hostile worker
// was merged, then every honest worker's tile was refused and the honest worker blocklisted.
TEST_F(SceneFactsTest, ABorderlessTileIsRefusedAndTheHonestWorkersAreMerged) {
    start();
    const std::string id = submitOk(rawSpec(sceneWith(1)));
    const std::string evil = registerWorker("evil"), good = registerWorker("good");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(evil, &l));
    v1::CompleteWorkReply r = complete(evil, l, tileFor(l.unit(), 0.5f, 0));
    EXPECT_FALSE(r.merged());
    EXPECT_NE(r.note().find("data window"), std::string::npos) << r.note();
    renderAll(good, 0.5f, 1);
    const v1::JobInfo j = job(id);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE) << j.error();
    EXPECT_EQ(j.failed_attempts(), 1u);
    v1::ListWorkersReply workers;
    auto c = ctx();
    ASSERT_TRUE(client_->ListWorkers(c.get(), v1::ListWorkersRequest(), &workers).ok());
    for (const v1::WorkerInfo& w : workers.workers())
        if (w.name() == "good") {
            EXPECT_EQ(w.units_failed(), 0u);
            EXPECT_EQ(w.blocklisted_job_ids_size(), 0);
        }
}

// The value checks rest on the same facts: a non-negative filter's tiles hold no negative sums.
TEST_F(SceneFactsTest, ANegativeTileIsRefusedForANonNegativeFilter) {
    opts_.maxAttempts = 100;
    opts_.blocklistAfter = 100;
    start();
    const std::string w = registerWorker("w");
    // A box filter, and a camera without an rfilter (Nori's Gaussian, border 2).
    for (auto [scene, border] : {std::pair{sceneWith(1), 1}, std::pair{camera(""), 2}}) {
        const std::string id = submitOk(rawSpec(scene, 1));
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        ASSERT_EQ(l.unit().job_id(), id);
        auto hostile = [](WeightedTile& t) {
            for (size_t i = 0; i < t.pixelCount(); ++i)
                for (int k = 0; k < 3; ++k) t.rgbw[i * 4 + k] = -1e30f * t.rgbw[i * 4 + 3];
        };
        v1::CompleteWorkReply r = complete(w, l, tileFor(l.unit(), 0.5f, border, hostile));
        EXPECT_FALSE(r.merged()) << scene;
        EXPECT_NE(r.note().find("negative"), std::string::npos) << r.note();
        renderAll(w, 0.5f, border);
        EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
    }
}

// Facts the client sends are replaced by the scene's: a lie about the border or the sign does
// not change what a tile must be.
TEST_F(SceneFactsTest, TheClientsFactsGiveWayToTheScenes) {
    opts_.maxAttempts = 100;
    opts_.blocklistAfter = 100;
    start();
    v1::JobSpec s = rawSpec(sceneWith(2), 1);
    s.mutable_filter()->set_border(0);
    s.mutable_filter()->set_weight_min(-1);
    s.mutable_filter()->set_weight_max(5);
    const std::string id = submitOk(s);
    const std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_FALSE(complete(w, l, tileFor(l.unit(), 0.5f, 0)).merged());
    ASSERT_TRUE(lease(w, &l));
    auto negative = [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4] = -0.25f; };
    EXPECT_FALSE(complete(w, l, tileFor(l.unit(), 0.5f, 2, negative)).merged());
    renderAll(w, 0.5f, 2);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
    EXPECT_EQ(job(id).failed_attempts(), 2u);
}

// With filter importance sampling a tile covers itself only, and each pixel's weight is what
// its own samples give: a box's samples weigh 1 each, a Mitchell filter's pixels count their
// samples whatever the signs of their sums.
TEST_F(SceneFactsTest, AnImportanceSampledFilterWantsTheTileAndItsSamplesWeights) {
    opts_.maxAttempts = 100;
    opts_.blocklistAfter = 100;
    start();
    const std::string w = registerWorker("w");
    for (const char* type : {"box", "mitchell"}) {
        const std::string scene =
            camera(fmt::format("<rfilter type=\"{}\"><float name=\"radius\" value=\"2\"/><boolean "
                               "name=\"importance\" value=\"true\"/></rfilter>\n",
                               type));
        const std::string id = submitOk(rawSpec(scene, 1));
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        ASSERT_EQ(l.unit().job_id(), id);
        // A border, as a splatting worker would send.
        v1::CompleteWorkReply r = complete(w, l, tileFor(l.unit(), 0.5f, 2));
        EXPECT_FALSE(r.merged()) << type;
        EXPECT_NE(r.note().find("data window"), std::string::npos) << r.note();
        // Twice the weight its one sample can give.
        ASSERT_TRUE(lease(w, &l));
        auto heavy = [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4 + 3] = 2; };
        r = complete(w, l, tileFor(l.unit(), 0.5f, 0, heavy));
        EXPECT_FALSE(r.merged()) << type;
        EXPECT_NE(r.note().find("weight"), std::string::npos) << r.note();
        if (std::string(type) == "mitchell") {
            // A negative sum is a sample of a negative lobe.
            ASSERT_TRUE(lease(w, &l));
            auto negative = [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4] = -1; };
            EXPECT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 0, negative)).merged());
        }
        renderAll(w, 0.5f, 0);
        EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
    }
}

// A scene whose filter the coordinator cannot read is refused at submission, saying where.
TEST_F(SceneFactsTest, AnUnreadableFilterIsRefusedAtSubmission) {
    start();
    struct Case {
        std::string scene, want;
    } cases[] = {
        {"not a scene", "scene.xml:1: XML error"},
        {camera("<rfilter type=\"lanczos\"/>\n"), "scene.xml:5: unknown rfilter type"},
        {camera("<rfilter type=\"box\">\n<float name=\"radius\" value=\"1px\"/></rfilter>\n"),
         "scene.xml:6: <float>: \"1px\" is not a number"},
    };
    for (const Case& c : cases) {
        grpc::Status st = submit(rawSpec(c.scene), nullptr);
        EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.scene;
        EXPECT_NE(st.error_message().find(c.want), std::string::npos) << st.error_message();
    }
}

}  // namespace
