// The MIS weight (lighting.h): the power heuristic. Two strategies' weights sum to 1, equal
// densities share equally, and the denser strategy gets more of the weight than under the
// balance heuristic.
#include <gtest/gtest.h>

#include "tessera/render/integrators/lighting.h"

namespace tessera {
namespace {

TEST(MisWeight, PowerHeuristic) {
    EXPECT_FLOAT_EQ(misWeight(1.0f, 1.0f), 0.5f);
    EXPECT_FLOAT_EQ(misWeight(3.0f, 1.0f), 0.9f);  // 9 / (9 + 1); balance: 0.75
    EXPECT_FLOAT_EQ(misWeight(1.0f, 3.0f), 0.1f);
    for (float a : {1e-3f, 0.2f, 1.0f, 7.0f, 1e3f})
        for (float b : {1e-3f, 0.5f, 2.0f, 1e4f})
            EXPECT_NEAR(misWeight(a, b) + misWeight(b, a), 1.0f, 1e-6f) << a << " " << b;
    // A strategy that cannot produce the sample gets nothing; one alone gets everything.
    EXPECT_EQ(misWeight(0.0f, 2.0f), 0.0f);
    EXPECT_EQ(misWeight(2.0f, 0.0f), 1.0f);
    EXPECT_EQ(misWeight(0.0f, 0.0f), 0.0f);
}

}  // namespace
}  // namespace tessera
