// The perspective camera's rays over SIMD lanes (Camera::sampleRays, camera/camera_lanes.h) are
// sampleRay's bit for bit, on every Highway target this build compiles that the CPU running
// the test supports: both film conventions, a camera-to-world map with rotation, scale and
// translation, film positions over the whole image and on its edges.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "simd_targets.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::bitsOf;

std::shared_ptr<Scene> sceneWith(CameraConvention convention) {
    const std::string xml =
        "<scene><integrator type=\"path_mis\"/>"
        "<camera type=\"perspective\"><integer name=\"width\" value=\"97\"/>"
        "<integer name=\"height\" value=\"61\"/><float name=\"fov\" value=\"47\"/>"
        "<float name=\"nearClip\" value=\"0.01\"/><float name=\"farClip\" value=\"300\"/>"
        "<transform name=\"toWorld\"><scale value=\"1.5, 0.75, 2\"/>"
        "<lookat origin=\"1, 2.5, -3\" target=\"0.2, 0.1, 0.3\" up=\"0.1, 1, 0\"/></transform>"
        "</camera></scene>";
    ParseOptions po;
    po.cameraConvention = convention;
    return std::static_pointer_cast<Scene>(loadSceneString(xml, "camera.xml", ".", po));
}

TEST(CameraSimd, LanesEqualSampleRayOnEveryTarget) {
    std::string names;
    for (CameraConvention convention : {CameraConvention::Nori, CameraConvention::Nori2015}) {
        auto scene = sceneWith(convention);
        const Camera& cam = *scene->camera();
        std::mt19937 rng(11);
        std::uniform_real_distribution<float> fx(0.0f, float(cam.width())),
            fy(0.0f, float(cam.height()));
        std::vector<Point2f> film;
        film.reserve(3003);
        for (int k = 0; k < 3000; ++k) film.emplace_back(fx(rng), fy(rng));
        film.emplace_back(0.0f, 0.0f);
        film.emplace_back(float(cam.width()), float(cam.height()));
        film.emplace_back(float(cam.width()) / 2, float(cam.height()) / 2);

        using C = CameraRayLanes;
        const size_t n = film.size(), m = (n + kCameraRayPad - 1) / kCameraRayPad * kCameraRayPad;
        std::vector<std::vector<float>> in(C::kIns, std::vector<float>(m)), out(C::kOuts);
        for (size_t k = 0; k < n; ++k) in[C::kFilmX][k] = film[k].x, in[C::kFilmY][k] = film[k].y;
        names = testing::forEachSimdTarget([&](const char* target) {
            ASSERT_TRUE(cam.sampleRays(testing::bindLanes<C>(in, out, n, m))) << target;
            for (size_t k = 0; k < n; ++k) {
                Ray3f r;
                const Color3f w = cam.sampleRay(r, film[k], Point2f(0.5f, 0.5f));
                ASSERT_EQ(w.r, 1.0f);
                const float scalar[C::kOuts] = {r.o.x, r.o.y, r.o.z,  r.d.x,
                                                r.d.y, r.d.z, r.mint, r.maxt};
                for (int q = 0; q < C::kOuts; ++q)
                    ASSERT_EQ(bitsOf(out[size_t(q)][k]), bitsOf(scalar[q]))
                        << target << ", lane " << k << ", output " << q;
            }
        });
        if (HasFatalFailure()) return;
    }
    std::printf("targets compared: %s\n", names.c_str());
}

}  // namespace
}  // namespace tessera
