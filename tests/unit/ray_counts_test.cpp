// The benchmarks' view of Accel (rayCounts, setStreamTiming): every ray of the stream calls is
// counted by kind, and the time inside them only while timing is on.
#include <gtest/gtest.h>

#include <vector>

#include "tessera/render/geometry/accel.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

std::shared_ptr<Scene> floorScene(const testing::ScratchDir& dir) {
    dir.write("floor.obj", "v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nf 1 2 3 4\n");
    const char* xml =
        "<scene><integrator type=\"path_mis\"/>"
        "<camera type=\"perspective\"><integer name=\"width\" value=\"8\"/>"
        "<integer name=\"height\" value=\"8\"/></camera>"
        "<mesh type=\"obj\"><string name=\"filename\" value=\"floor.obj\"/></mesh></scene>";
    return std::static_pointer_cast<Scene>(loadSceneString(xml, "floor.xml", dir.path()));
}

struct Streams {
    std::vector<Ray3f> rays;
    std::vector<uint32_t> lanes;
    std::vector<RayHit> hits;
    std::vector<uint8_t> blocked;
    explicit Streams(uint32_t n) : hits(n), blocked(n) {
        for (uint32_t k = 0; k < n; ++k) {
            rays.emplace_back(Point3f(-1.0f + 0.01f * float(k), 1, 0), Vector3f(0, -1, 0));
            lanes.push_back(k);
        }
    }
    void trace(const Accel& accel) {
        const auto n = uint32_t(lanes.size());
        accel.intersect(rays.data(), lanes.data(), n, true, hits.data());
        accel.occluded(rays.data(), lanes.data(), n, false, blocked.data());
    }
};

TEST(RayCounts, StreamRaysAreCountedByKindAndTimedOnlyWhenAsked) {
    testing::ScratchDir dir;
    auto scene = floorScene(dir);
    const Accel& accel = scene->accel();
    Streams s(40);

    setStreamTiming(false);
    const RayCounts a = rayCounts();
    s.trace(accel);
    const RayCounts b = rayCounts();
    EXPECT_EQ(b.intersect - a.intersect, 40u);
    EXPECT_EQ(b.intersectCoherent - a.intersectCoherent, 40u);
    EXPECT_EQ(b.occluded - a.occluded, 40u);
    EXPECT_EQ(b.occludedIncoherent - a.occludedIncoherent, 40u);
    EXPECT_EQ(b.streamNanos, a.streamNanos);
    for (uint32_t k = 0; k < 40; ++k) EXPECT_TRUE(s.hits[k].found()) << k;

    setStreamTiming(true);
    s.trace(accel);
    setStreamTiming(false);
    const RayCounts c = rayCounts();
    EXPECT_GT(c.streamNanos, b.streamNanos);
    s.trace(accel);
    EXPECT_EQ(rayCounts().streamNanos, c.streamNanos);
}

}  // namespace
}  // namespace tessera
