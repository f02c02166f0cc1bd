// The statistics helpers themselves, against known values, so that a broken helper cannot
// make every statistical test pass.
#include <gtest/gtest.h>

#include "stats.h"
#include "tessera/render/nori_tests/hypothesis.h"

namespace tessera::stats {
namespace {

TEST(StatsHelpers, Chi2PValuesMatchTables) {
    // Upper 5% and 1% points of chi-squared: 3.841 (1 dof), 18.307 (10 dof), 23.209 (10 dof).
    EXPECT_NEAR(hypothesis::chi2ComplementCdf(3.841459, 1), 0.05, 1e-6);
    EXPECT_NEAR(hypothesis::chi2ComplementCdf(18.307038, 10), 0.05, 1e-6);
    EXPECT_NEAR(hypothesis::chi2ComplementCdf(23.209251, 10), 0.01, 1e-6);
}

TEST(StatsHelpers, Chi2TestAcceptsAndRejects) {
    std::vector<double> exp(10, 100.0), same(10, 100.0), skew(10, 100.0);
    hypothesis::Result r = hypothesis::chi2Test(same, exp, 1000, 5, 0.01, 1);
    EXPECT_TRUE(r.passed);
    EXPECT_NEAR(r.pValue, 1.0, 1e-12);
    skew[0] = 150;
    skew[9] = 50;
    r = hypothesis::chi2Test(skew, exp, 1000, 5, 0.01, 1);
    EXPECT_NEAR(r.statistic, 50.0, 1e-9);
    EXPECT_EQ(r.dof, 9);
    EXPECT_LT(r.pValue, 1e-6);
    EXPECT_FALSE(r.passed);
    // Observations where nothing is expected fail outright.
    std::vector<double> e2 = {0, 100, 100}, o2 = {1, 99, 100};
    EXPECT_FALSE(hypothesis::chi2Test(o2, e2, 200, 5, 0.01, 1).passed);
}

TEST(StatsHelpers, Thresholds) {
    EXPECT_NEAR(zThreshold(0.05), 1.959964, 1e-5);
    EXPECT_NEAR(zThreshold(0.001), 3.290527, 1e-5);
    EXPECT_NEAR(tThreshold(0.05, 10), 2.228139, 1e-5);
}

TEST(StatsHelpers, GaussLegendreIsExactForCubics) {
    auto f = [](double x, double y) { return x * x * x + 3 * y * y - x * y + 1; };
    // Integral over [0,2] x [1,3]: 8 + 52 - 8 + 4 = 56.
    EXPECT_NEAR(integrate2D(f, 0, 2, 1, 3), 56.0, 1e-9);
}

}  // namespace
}  // namespace tessera::stats
