// What a job's EXR says of its samples: a target-error image's count per pixel is the mean its
// tiles got, with the cap said apart; a uniform one's is its spp.
#include <string>

#include "hostile_fixture.h"
#include "tessera/image.h"

namespace tessera::coord::testing {
namespace {

TEST_F(HostileTest, ATargetErrorImageSaysTheSamplesItGotNotTheCap) {
    start();
    v1::JobSpec s = spec(16);
    s.set_target_error(0.5);  // constant tiles: every tile stops at its minimum passes
    const std::string id = submitOk(s);
    const std::string w = registerWorker("w");
    renderAll(w);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    Metadata meta;
    readExr((dir_ / "results" / (id + ".exr")).string(), &meta);
    ASSERT_TRUE(meta.count("samplesPerPixel")) << "no samplesPerPixel";
    const double mean = std::stod(meta["tessera.meanSpp"]);
    EXPECT_LT(mean, 16.0);
    EXPECT_EQ(std::stoi(meta["tessera.spp"]), int(std::lround(mean)));
    EXPECT_EQ(meta["samplesPerPixel"], meta["tessera.spp"]);
    EXPECT_EQ(meta["tessera.maxSpp"], "16");
    EXPECT_EQ(std::stoi(meta["tessera.sppMin"]), 4);
}

TEST_F(HostileTest, AUniformImageSaysItsSpp) {
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w");
    renderAll(w);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    Metadata meta;
    readExr((dir_ / "results" / (id + ".exr")).string(), &meta);
    EXPECT_EQ(meta["samplesPerPixel"], "4");
    EXPECT_EQ(meta["tessera.spp"], "4");
    EXPECT_EQ(meta.count("tessera.maxSpp"), 0u);
    // The estimate comes with whether it can be trusted, as the job says it.
    ASSERT_EQ(meta.count("tessera.estRelMSE"), 1u);
    ASSERT_EQ(meta.count("tessera.estReliable"), 1u);
    const bool reliable = job(id).error_estimate_reliability() == v1::ESTIMATE_RELIABILITY_RELIABLE;
    EXPECT_EQ(meta["tessera.estReliable"], reliable ? "1" : "0");
}

TEST_F(HostileTest, AnEstimateNotReliableYetSaysSoInTheImage) {
    start();
    const std::string id = submitOk(spec(2));  // one pass per half: never reliable
    renderAll(registerWorker("w"));
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    Metadata meta;
    readExr((dir_ / "results" / (id + ".exr")).string(), &meta);
    ASSERT_EQ(meta.count("tessera.estRelMSE"), 1u);
    EXPECT_EQ(meta["tessera.estReliable"], "0");
}

}  // namespace
}  // namespace tessera::coord::testing
