// The checkpoint format on its own: what is written is read back, and damage is refused.
#include "checkpoint.h"

#include <gtest/gtest.h>

#include <cstring>

namespace tessera::coord {
namespace {

TEST(Checkpoint, RoundTrips) {
    std::vector<bool> merged(37);
    for (size_t u = 0; u < merged.size(); u += 3) merged[u] = true;
    const std::string state = "estimator state bytes";
    const std::string bytes = encodeCheckpoint(merged, state);
    Checkpoint c;
    ASSERT_EQ(decodeCheckpoint(bytes, 37, &c), "");
    EXPECT_EQ(c.merged, merged);
    EXPECT_EQ(c.estimator, state);
}

TEST(Checkpoint, RefusesDamageAnotherUnitCountAndOtherFiles) {
    const std::string bytes = encodeCheckpoint(std::vector<bool>(10, true), "state");
    Checkpoint c;
    std::string damaged = bytes;
    damaged[damaged.size() - 1] ^= 1;
    EXPECT_NE(decodeCheckpoint(damaged, 10, &c).find("checksum"), std::string::npos);
    EXPECT_NE(decodeCheckpoint(bytes, 11, &c).find("holds 10 units"), std::string::npos);
    EXPECT_NE(decodeCheckpoint("not a checkpoint", 10, &c), "");
    EXPECT_NE(decodeCheckpoint("", 10, &c), "");
    EXPECT_NE(decodeCheckpoint(bytes.substr(0, 17), 10, &c), "");  // cut in its bits
}

// A version-1 checkpoint has no checksum: one flipped bit in it would be merged unseen.
TEST(Checkpoint, RefusesVersionOneWhichCannotBeVerified) {
    // Version 1: magic, version, unit count (no checksum), then the bits and the state.
    std::string v1(12, '\0');
    const uint32_t magic = 0x4b435354, version = 1, units = 3;
    std::memcpy(&v1[0], &magic, 4);
    std::memcpy(&v1[4], &version, 4);
    std::memcpy(&v1[8], &units, 4);
    v1 += char(0b101);
    v1 += "old";
    Checkpoint c;
    const std::string why = decodeCheckpoint(v1, 3, &c);
    EXPECT_NE(why.find("without a checksum"), std::string::npos) << why;
    EXPECT_TRUE(c.merged.empty());
}

}  // namespace
}  // namespace tessera::coord
