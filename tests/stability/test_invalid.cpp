// The invalid-sample mechanism: every NaN, infinite or negative sample is counted per tile,
// summed by the Accumulator, never merged into the image, carried by the tile EXR encoding,
// and printed by `tessera render` and stored in its EXR metadata.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "harness.h"
#include "scenes.h"
#include "tessera/image.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/integrators/integrator.h"
#include "tessera/render/render/render.h"
#include "tessera/render/samplers/sampler.h"
#include "tessera/render/scene/scene.h"
#include "tessera/weighted_tile.h"

namespace tessera {
// Test-only integrator: 10% NaN, 10% +Inf, 10% negative, the rest exactly 1, chosen by the
// first number it draws (so the expected count can be replayed from the sampler).
class PoisonIntegrator final : public Integrator {
public:
    explicit PoisonIntegrator(const PropertyList&) {}
    Color3f Li(const Scene&, Sampler& s, const Ray3f&) const override {
        float u = s.next1D();
        if (u < 0.1f) return Color3f(std::nanf(""), 1, 1);
        if (u < 0.2f) return Color3f(1, kInfinity, 1);
        if (u < 0.3f) return Color3f(1, 1, -1e-3f);
        return Color3f(1.0f);
    }
};
TESSERA_REGISTER_CLASS(PoisonIntegrator, "stability_poison");
}  // namespace tessera

namespace stab {
namespace {

TEST(InvalidSamples, InvalidSampleAccounting) {
    MeshData q;
    q.addQuad({-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0});
    writeObj(workDir() + "/poison.obj", q);
    const int W = 20, H = 12, spp = 16;
    std::string cam = cameraXml({0, 0, 3}, {0, 0, 0}, {0, 1, 0}, 40, W, H, 1e-3f, 100);
    auto scene = loadGenerated(
        "poison", sceneXml("stability_poison", spp, cam, meshXml("poison.obj", diffuse(0.5f))));
    // Replay the renderer's draws: pixel jitter, lens, then the integrator's number.
    auto s = scene->sampler()->clone();
    uint64_t expected = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            for (int i = 0; i < spp; ++i) {
                s->startSample(7, uint32_t(x), uint32_t(y), uint64_t(i));
                s->next2D();
                s->next2D();
                expected += s->next1D() < 0.3f;
            }
    RenderResult res = render(*scene, 7);
    bool clean = true;
    for (float v : res.img.rgb) clean &= std::abs(v - 1) < 1e-5f;

    // Per tile, and through the tile EXR encoding the farm uses.
    uint64_t perTile = 0, decoded = 0;
    for (const Rect& t : makeTiles(W, H, 8)) {
        WeightedTile wt;
        renderTile(*scene, t, SampleRange{0, uint64_t(spp)}, 7, *s, wt);
        perTile += wt.invalidSamples;
        decoded += decodeTileExr(encodeTileExr(wt)).invalidSamples;
    }
    Row r;
    r.caseId = "invalid samples: counted, dropped";
    r.expected = fmt::format("{} invalid, image exactly 1", expected);
    r.measured = fmt::format("render {}, tiles {}, decoded {}, image {}", res.invalid, perTile,
                             decoded, clean ? "exactly 1" : "polluted");
    r.tolerance = "0";
    r.invalid = 0;  // the row's own subject; its renderer is the test plugin
    r.pass = expected > 0 && res.invalid == expected && perTile == expected &&
             decoded == expected && clean;
    record(r);
    EXPECT_TRUE(r.pass) << r.measured;
}

// `tessera render` on a light so bright (3e38, still finite) that emitter samples overflow.
TEST(InvalidSamples, InvalidSamplesReported) {
    Row r;
    r.caseId = "invalid samples: tessera render output + EXR";
    r.expected = "N > 0 printed and in tessera.invalidSamples";
    r.tolerance = "0";
    if (tesseraBinary().empty()) {
        r.measured = "no --tessera binary given";
        record(r);
        FAIL() << "run with --tessera PATH";
    }
    MeshData recv, light;
    // Points of the receiver 0.05 below the light see it with a solid-angle density ~1e-3:
    // radiance / pdf overflows float there.
    recv.addQuad({-2, -2, 0}, {2, -2, 0}, {2, 2, 0}, {-2, 2, 0});
    light.addQuad({-0.5f, -0.5f, 0.05f}, {-0.5f, 0.5f, 0.05f}, {0.5f, 0.5f, 0.05f},
                  {0.5f, -0.5f, 0.05f});  // -z
    writeObj(workDir() + "/hot_recv.obj", recv);
    writeObj(workDir() + "/hot_light.obj", light);
    std::string cam = cameraXml({2.5f, 0.3f, 0.6f}, {0, 0, 0}, {0, 0, 1}, 60, 16, 16, 1e-3f, 100);
    std::string xml = sceneXml("direct_ems", 4, cam,
                               meshXml("hot_recv.obj", diffuse(0.5f)) +
                                   meshXml("hot_light.obj", diffuse(0), areaLight(3e38f)));
    std::string sceneFile = workDir() + "/hot.xml", exr = workDir() + "/hot.exr";
    std::ofstream(sceneFile) << xml;
    int status = 0;
    std::string out = runCommand(
        "\"" + tesseraBinary() + "\" render \"" + sceneFile + "\" -o \"" + exr + "\" --threads 2",
        status);
    uint64_t printed = 0;
    bool found = false;
    if (size_t k = out.find(" invalid samples"); k != std::string::npos) {
        size_t b = out.rfind(' ', k - 1);
        printed = std::stoull(out.substr(b + 1, k - b - 1));
        found = true;
    }
    Metadata meta;
    uint64_t stored = 0;
    bool finite = true;
    try {
        Image img = readExr(exr, &meta);
        for (float v : img.rgb) finite &= std::isfinite(v) && v >= 0;
        stored = std::stoull(meta.at("tessera.invalidSamples"));
    } catch (const std::exception& e) {
        out += e.what();
        finite = false;
    }
    r.measured =
        fmt::format("printed {}, stored {}, image {}", found ? std::to_string(printed) : "none",
                    stored, finite ? "finite" : "NOT finite");
    r.pass = status == 0 && found && printed > 0 && stored == printed && finite;
    record(r);
    EXPECT_TRUE(r.pass) << r.measured << "\n" << out;
}

}  // namespace
}  // namespace stab
