// path_guided on a farm: the parameters a farm's coordinator shares with the integrator
// (guiding/guide_config.h).
#include <gtest/gtest.h>

#include <cmath>

#include "tessera/render/guiding/guide_config.h"

namespace tessera {
// Named, not anonymous: the unity build puts this file beside the other unit tests.
namespace guide_wire_test {

// ---- Parameters

TEST(GuideConfig, SetsTheIntegratorsParameters) {
    GuideConfig c;
    std::string why = "x";
    EXPECT_TRUE(setGuideParameter(c, "trainingSpp", 4, &why));
    EXPECT_TRUE(why.empty());
    EXPECT_TRUE(setGuideParameter(c, "trainingBudget", 0.25, &why));
    EXPECT_TRUE(setGuideParameter(c, "spatialThreshold", 100.5, &why));
    EXPECT_TRUE(setGuideParameter(c, "directionalThreshold", 0.02, &why));
    EXPECT_TRUE(setGuideParameter(c, "guideKiB", 128, &why));
    EXPECT_TRUE(why.empty());
    EXPECT_EQ(c.trainingSpp, 4);
    EXPECT_EQ(c.trainingBudget, 0.25f);
    EXPECT_EQ(c.params.spatialThreshold, 100.5);
    EXPECT_EQ(c.params.directionalThreshold, double(0.02f));  // a float, as the XML's
    EXPECT_EQ(c.params.maxBytes, size_t(128) << 10);
    EXPECT_EQ(GuideConfig().params.directionalThreshold, double(0.01f));
}
TEST(GuideConfig, RefusesWhatTheIntegratorRefuses) {
    const std::pair<const char*, double> bad[] = {
        {"trainingSpp", 0},          {"trainingSpp", 1.5},        {"trainingBudget", -1},
        {"trainingBudget", 65},      {"trainingBudget", NAN},     {"spatialThreshold", 0.5},
        {"directionalThreshold", 0}, {"directionalThreshold", 1}, {"guideKiB", 63},
        {"guideKiB", 1e12}};
    for (auto [name, value] : bad) {
        GuideConfig c;
        std::string why;
        EXPECT_TRUE(setGuideParameter(c, name, value, &why)) << name;
        EXPECT_FALSE(why.empty()) << name << " " << value;
        EXPECT_EQ(c.trainingSpp, 1);
        EXPECT_EQ(c.trainingBudget, 0.125f);
        EXPECT_EQ(c.params.spatialThreshold, 12000);
        EXPECT_EQ(c.params.maxBytes, size_t(16) << 20);
    }
    std::string why;
    GuideConfig c;
    setGuideParameter(c, "trainingSpp", 0, &why);
    EXPECT_EQ(why, "must be at least 1");
    EXPECT_FALSE(setGuideParameter(c, "bsdfFraction", 0.5, &why));
    EXPECT_FALSE(setGuideParameter(c, "maxDepth", 3, nullptr));
}
TEST(GuideConfig, SchedulesDoublingIterationsWithinTheBudget) {
    GuideConfig c;
    EXPECT_EQ(trainingSchedule(c, 256), (std::vector<uint64_t>{1, 2, 4, 8, 16}));
    c.trainingSpp = 3;
    c.trainingBudget = 0.5f;
    EXPECT_EQ(trainingSchedule(c, 64), (std::vector<uint64_t>{3, 6, 12}));
    c.trainingBudget = 0;
    EXPECT_TRUE(trainingSchedule(c, 64).empty());
    c.trainingBudget = 64;
    // 3, 6, ... 3 * 2^62: doubling stops before it would overflow.
    EXPECT_EQ(trainingSchedule(c, ~uint64_t(0)).size(), 63u);
}

}  // namespace guide_wire_test
}  // namespace tessera
