// Cases 11 and 12 of issue 6: orientation conventions and bad meshes.
#include <gtest/gtest.h>

#include <fstream>

#include "core/error.h"
#include "harness.h"
#include "scene/parser.h"
#include "scene/scene.h"
#include "scenes.h"

namespace stab {
namespace {

// Reversed winding with vertex normals that still face into the room: shading, emission
// side and ray offsets all follow the normals, so the image must not change (z-test against
// the plain box); without normals the walls would face away, which Nori semantics render
// black, so that variant is not a "must be equal" case.
TEST(Stability, FlippedWindingSameImage) {
    BoxOptions o;
    auto plain = loadGenerated("wind_plain", cornellBox("wind_plain", o));
    o.normals = true;
    o.flipWinding = true;
    auto flipped = loadGenerated("wind_flip", cornellBox("wind_flip", o));
    RenderResult a = render(*plain, 11), b = render(*flipped, 12);
    Comparison c = compareRenders(a.img, b.img);
    Row r;
    r.caseId = "11 flipped winding + room-facing normals";
    r.expected = fmt::format("mean {:.4f} (as wound)", c.meanA);
    r.measured = fmt::format("mean {:.4f}, max|z| {:.2f}", c.meanB, c.maxAbsZ);
    r.tolerance = fmt::format("|z| <= {:.2f} (16 blocks)", c.zCrit);
    r.invalid = a.invalid + b.invalid;
    r.pass = c.pass && r.invalid == 0;
    record(r);
    EXPECT_TRUE(c.pass) << c.maxAbsZ;
}

// A closed box lit only from outside (a large light above it) must be exactly black inside,
// for every direct integrator and path tracer, with flat normals and with shading normals tilted far
// towards the light (which tempts a naive integrator to light the inside through the wall).
TEST(Stability, ClosedBoxBlackInside) {
    for (bool tilted : {false, true}) {
        MeshData box = cube({0, 0, 0}, {1, 1, 1}, 0, /*inward=*/true);
        if (tilted) {
            box.setFaceNormals();
            for (Normal3f& n : box.n) n = normalize(n + Vector3f(0.5f, 0.84f, 0.2f));
        }
        writeObj(workDir() + "/closed_box.obj", box);
        MeshData light;
        light.addQuad({-5, 3, -5}, {5, 3, -5}, {5, 3, 5}, {-5, 3, 5});  // faces -y
        writeObj(workDir() + "/closed_light.obj", light);
        std::string body = meshXml("closed_box.obj", diffuse(0.8f)) +
                           meshXml("closed_light.obj", diffuse(0), areaLight(5));
        for (const char* integ : {"direct_ems", "direct_mats", "direct_mis", "direct", "whitted",
                                  "path_mats", "path_ems", "path_mis"}) {
            std::string cam = cameraXml({-0.5f, -0.7f, 0.6f}, {0.6f, 0.9f, -0.5f}, {0, 1, 0}, 100,
                                        32, 32, 1e-4f, 100);
            std::string name = fmt::format("closed_{}_{}", integ, tilted);
            auto scene = loadGenerated(name, sceneXml(integ, 32, cam, body));
            RenderResult res = render(*scene, 21);
            double maxv = 0;
            size_t lit = 0;
            for (float v : res.img.rgb) {
                maxv = std::max(maxv, double(v));
                lit += v != 0;
            }
            Row r;
            r.caseId = fmt::format("11 closed box lit outside, {}{}", integ,
                                   tilted ? ", tilted normals" : "");
            r.expected = "0 exactly";
            r.measured = fmt::format("max {:.3g}, {} nonzero", maxv, lit);
            r.tolerance = "0";
            r.invalid = res.invalid;
            r.pass = maxv == 0 && res.invalid == 0;
            record(r);
            EXPECT_EQ(maxv, 0.0) << integ << " tilted=" << tilted;
        }
    }
}

void writeText(const std::string& path, const std::string& text) {
    std::ofstream o(path);
    o << text;
}

// Case 12: meshes with NaN/Inf vertices are rejected with the file and line; degenerate
// triangles (repeated or collinear vertices) are dropped and change nothing at all.
TEST(Stability, BadMeshes) {
    struct Bad {
        const char* name;
        const char* obj;
        const char* mustContain;
    };
    const std::string quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
    for (Bad b : {Bad{"nan vertex", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", ":3:"},
                  Bad{"inf vertex", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", ":2:"},
                  Bad{"huge vertex", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", ":2:"},
                  Bad{"overflowing triangle", "v -3e38 -3e38 0\nv 3e38 -3e38 0\nv 0 3e38 0\nf 1 2 3\n",
                      "overflow"},
                  Bad{"only degenerate", "v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\nf 1 1 2\n",
                      "degenerate"}}) {
        std::string file = workDir() + "/bad_mesh.obj";
        writeText(file, b.obj);
        std::string cam = cameraXml({0.5f, 0.5f, 3}, {0.5f, 0.5f, 0}, {0, 1, 0}, 40, 8, 8, 1e-3f, 100);
        std::string xml = sceneXml("direct_mis", 1, cam, meshXml("bad_mesh.obj", diffuse(0.5f)));
        std::string msg;
        bool threw = false;
        try {
            loadGenerated("bad_mesh", xml);
        } catch (const SceneError& e) {
            threw = true;
            msg = e.what();
        }
        bool ok = threw && msg.find("bad_mesh.obj") != std::string::npos &&
                  msg.find(b.mustContain) != std::string::npos;
        Row r;
        r.caseId = fmt::format("12 {}", b.name);
        r.expected = fmt::format("load error naming bad_mesh.obj, \"{}\"", b.mustContain);
        r.measured = threw ? "error: " + msg.substr(msg.find("bad_mesh.obj")) : "loaded";
        if (r.measured.size() > 90) r.measured = r.measured.substr(0, 87) + "...";
        r.tolerance = "-";
        r.pass = ok;
        record(r);
        EXPECT_TRUE(ok) << b.name << ": " << msg;
    }

    // Degenerate triangles mixed into a valid light and a valid receiver: same image, bit
    // for bit, as without them (same seed).
    std::string cam = cameraXml({0.5f, 0.5f, 3}, {0.5f, 0.5f, 0}, {0, 1, 0}, 40, 24, 24, 1e-3f, 100);
    auto sceneWith = [&](bool degenerate) {
        std::string recv = quad + "f 1 2 3\nf 1 3 4\n";
        std::string lite = "v 0.2 0.2 1\nv 0.8 0.2 1\nv 0.8 0.8 1\nv 0.2 0.8 1\nf 1 3 2\nf 1 4 3\n";
        if (degenerate) {
            recv += "v 0.5 0.5 0\nf 1 1 2\nf 1 3 5\nf 2 2 2\n";     // repeated, collinear
            lite += "v 0.5 0.5 1\nf 1 5 3\nf 4 4 1\n";
        }
        std::string tag = degenerate ? "deg" : "clean";
        writeText(workDir() + "/recv_" + tag + ".obj", recv);
        writeText(workDir() + "/lite_" + tag + ".obj", lite);
        std::string body = meshXml("recv_" + tag + ".obj", diffuse(0.5f)) +
                           meshXml("lite_" + tag + ".obj", diffuse(0), areaLight(3));
        return loadGenerated("degenerate_" + tag, sceneXml("direct_mis", 16, cam, body));
    };
    RenderResult a = render(*sceneWith(false), 31), b = render(*sceneWith(true), 31);
    size_t differ = 0;
    for (size_t i = 0; i < a.img.rgb.size(); ++i) differ += a.img.rgb[i] != b.img.rgb[i];
    Row r;
    r.caseId = "12 degenerate triangles mixed in";
    r.expected = "image identical (same seed)";
    r.measured = fmt::format("{} differing values, mean {:.4f}", differ, imageMean(b.img));
    r.tolerance = "0";
    r.invalid = a.invalid + b.invalid;
    r.pass = differ == 0 && r.invalid == 0 && imageMean(a.img) > 0;
    record(r);
    EXPECT_EQ(differ, 0u);
}

}  // namespace
}  // namespace stab
