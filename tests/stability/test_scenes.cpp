// Cases 11 and 12 of the suite (docs/stability.md): orientation conventions and bad meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "harness.h"
#include "scenes.h"
#include "tessera/render/core/error.h"
#include "tessera/render/core/ray.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace stab {
namespace {

// Reversed winding with vertex normals that still face into the room: shading, emission
// side and ray offsets all follow the normals, so the image must not change (z-test against
// the plain box); without normals the walls would face away, which Nori semantics render
// black, so that variant is not a "must be equal" case.
TEST(Scenes, FlippedWindingSameImage) {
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
// for every direct integrator and path tracer, with flat normals and with shading normals tilted
// far towards the light (which tempts a naive integrator to light the inside through the wall).
TEST(Scenes, ClosedBoxBlackInside) {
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

// Black fringes (case 11): where shading and geometric normals disagree, a surface that is
// lit must not go black. A diffuse plane (albedo a) on a coarse grid whose vertex normals
// tilt by up to 80° in all directions lies inside a closed box that emits radiance 1
// everywhere (walls of albedo 0), so light arrives from the whole geometric hemisphere.
// With shading normal n at angle θ from the geometric normal, directions of n's hemisphere
// below the plane are blocked by the plane itself (the light-leak rule) and the rest see
// radiance 1, so one bounce gives exactly
//     L1 = a/π ∫_{H(n) ∩ H(ng)} cos_n dω = a (1 + cos θ) / 2
// (the projected solid angle of the geometric hemisphere seen from n is π(1 + cos θ)/2),
// whatever the view direction. `direct_mis` must equal L1 along every ray, θ taken from the
// renderer's own shading frame at the hit, which must stay inside the 80° cone, so
// L1 >= a (1 + cos 80°) / 2 = 0.587 a. A path tracer can only add light the plane reflects
// once more (blocked directions come back to it), and never more than flat normals give,
// so `path_mis` must lie in [L1, a]. Each ray: 1024 samples, z = distance outside the
// expected value or interval in measured standard errors, Šidák-corrected over the rays to
// level kAlpha. A fringe is a ray that sees the plane from its geometric front but below
// the hemisphere of the interpolated normal (the test counts them and requires some): a
// renderer that evaluates the BSDF there as is returns exactly 0. Every row also renders
// the plane (48 x 32, 16 spp) and requires no pixel to be exactly 0. Flat normals are the
// control: a along every ray for both integrators.
TEST(Scenes, ShadingNormalsNoBlackFringes) {
    const float albedo = 0.8f, maxTiltDeg = 80;
    const int cells = 6;  // coarse: strongly interpolated normals over large triangles
    auto planeMesh = [&](bool tilted) {
        MeshData m;
        std::mt19937 rng(0x5eed0011);
        std::uniform_real_distribution<float> U(0, 1);
        const float tilts[] = {0, 40, 60, 70, maxTiltDeg};
        auto id = [&](int i, int j) { return uint32_t(i * (cells + 1) + j); };
        for (int i = 0; i <= cells; ++i)
            for (int j = 0; j <= cells; ++j) {
                m.p.push_back(Point3f(-1 + 2.0f * i / cells, 0, -1 + 2.0f * j / cells));
                float th = tilts[std::min(4, int(U(rng) * 5))] * float(M_PI / 180);
                float ph = U(rng) * float(2 * M_PI);
                if (tilted)
                    m.n.push_back(Normal3f(std::sin(th) * std::cos(ph), std::cos(th),
                                           std::sin(th) * std::sin(ph)));
            }
        for (int i = 0; i < cells; ++i)
            for (int j = 0; j < cells; ++j) {  // wound to face +y
                m.f.push_back({id(i, j), id(i, j + 1), id(i + 1, j + 1)});
                m.f.push_back({id(i, j), id(i + 1, j + 1), id(i + 1, j)});
            }
        return m;
    };
    writeObj(workDir() + "/fringe_box.obj", cube({0, 0, 0}, {2, 2, 2}, 0, /*inward=*/true));
    const Point3f eye(0.1f, 0.9f, 1.8f);
    uint64_t seed = 1100;
    for (bool tilted : {true, false})
        for (const char* integ : {"direct_mis", "path_mis"}) {
            std::string tag = fmt::format("fringe_{}_{}", integ, tilted ? "tilted" : "flat");
            writeObj(workDir() + "/" + tag + ".obj", planeMesh(tilted));
            std::string body = meshXml("fringe_box.obj", diffuse(0), areaLight(1)) +
                               meshXml(tag + ".obj", diffuse(albedo));
            std::string cam = cameraXml(eye, {0, 0, -0.3f}, {0, 1, 0}, 75, 48, 32, 1e-4f, 100);
            auto scene = loadGenerated(tag, sceneXml(integ, 16, cam, body));

            // One ray per target on a grid over the plane (away from its rim).
            const int k = tilted ? 20 : 8;
            const uint64_t n = 1024;
            const double zc = zCritical(kAlpha, k * k);
            double maxZ = 0, minRatio = INFINITY, minRatioSe = 0, minLo = INFINITY;
            uint64_t invalid = 0, fringes = 0, zeroRays = 0, missed = 0;
            for (int u = 0; u < k; ++u)
                for (int v = 0; v < k; ++v) {
                    Point3f target(-0.95f + 1.9f * (u + 0.5f) / k, 0,
                                   -0.95f + 1.9f * (v + 0.5f) / k);
                    Ray3f ray(eye, normalize(target - eye));
                    Intersection its;
                    if (!scene->rayIntersect(ray, its) || its.mesh->emitter()) {
                        ++missed;
                        continue;
                    }
                    // The interpolated normal as the mesh gives it (barycentrics from the hit
                    // point), before anything the renderer may do to it.
                    const Mesh& mesh = *its.mesh;
                    const uint32_t* t = mesh.triangle(its.primIndex);
                    Point3f p0 = mesh.position(t[0]), p1 = mesh.position(t[1]),
                            p2 = mesh.position(t[2]);
                    float area = norm(cross(p1 - p0, p2 - p0));
                    float b1 = norm(cross(its.p - p0, p2 - p0)) / area,
                          b2 = norm(cross(p1 - p0, its.p - p0)) / area, b0 = 1 - b1 - b2;
                    Normal3f ni = tilted
                                      ? normalize(mesh.normal(t[0]) * b0 + mesh.normal(t[1]) * b1 +
                                                  mesh.normal(t[2]) * b2)
                                      : its.ng;
                    fringes += dot(ni, -ray.d) <= 0 && dot(its.ng, -ray.d) > 0;
                    double cosTilt = std::abs(dot(its.shFrame.n, its.ng));
                    double lo = albedo * (1 + cosTilt) / 2, hi = albedo;
                    minLo = std::min(minLo, lo);
                    if (std::string(integ) == "direct_mis") hi = lo;
                    Estimate e = estimateLi(*scene, ray, n, seed++);
                    invalid += e.invalid;
                    zeroRays += e.mean == 0;
                    if (e.mean / albedo < minRatio) {
                        minRatio = e.mean / albedo;
                        minRatioSe = e.se / albedo;
                    }
                    // Distance outside [lo, hi] in standard errors (0 inside).
                    double off = std::max({0.0, lo - e.mean, e.mean - hi});
                    maxZ = std::max(maxZ, off == 0 ? 0.0 : (e.se > 0 ? off / e.se : INFINITY));
                }
            RenderResult img = render(*scene, seed++);
            size_t zeroPixels = 0;
            for (int y = 0; y < img.img.height; ++y)
                for (int x = 0; x < img.img.width; ++x) {
                    const float* c = img.img.at(x, y);
                    zeroPixels += c[0] == 0 && c[1] == 0 && c[2] == 0;
                }
            Row r;
            r.caseId = fmt::format("11 {} normals, uniform light, {}",
                                   tilted ? "shading (≤80° tilt)" : "flat", integ);
            r.expected = !tilted ? fmt::format("L = a = {} per ray", fmtf(albedo))
                         : std::string(integ) == "direct_mis"
                             ? "L = a(1+cosθ)/2 per ray (≥ 0.587 a)"
                             : "a(1+cosθ)/2 ≤ L ≤ a per ray";
            r.measured = fmt::format(
                "max z {:.2f}; min (1+cosθ)/2 {:.3f}, min L/a {:.3f} (se {:.3f}); {} rays{}, {} "
                "zero; {} of {} pixels zero",
                maxZ, minLo / albedo, minRatio, minRatioSe, k * k - missed,
                tilted ? fmt::format(" ({} fringe)", fringes) : "", zeroRays, zeroPixels,
                img.img.width * img.img.height);
            r.tolerance = fmt::format("z <= {:.2f} ({} rays x {} spp)", zc, k * k, n);
            r.invalid = invalid + img.invalid;
            // Coverage: every target is on the plane, and the tilted plane has fringe rays.
            // The shading frame the renderer uses stays within the 80° cone of the normals.
            const double floor = albedo * (1 + std::cos(maxTiltDeg * M_PI / 180)) / 2 - 1e-6;
            r.pass = maxZ <= zc && missed == 0 && zeroRays == 0 && zeroPixels == 0 &&
                     r.invalid == 0 && minLo >= floor && (!tilted || fringes >= 10);
            record(r);
            EXPECT_TRUE(r.pass) << r.caseId << ": " << r.measured;
        }
}

void writeText(const std::string& path, const std::string& text) {
    std::ofstream o(path);
    o << text;
}

// Case 12: meshes with NaN/Inf vertices are rejected with the file and line; degenerate
// triangles (repeated or collinear vertices) are dropped and change nothing at all.
TEST(Scenes, BadMeshes) {
    struct Bad {
        const char* name;
        const char* obj;
        const char* mustContain;
    };
    const std::string quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
    for (Bad b :
         {Bad{"nan vertex", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", ":3:"},
          Bad{"inf vertex", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", ":2:"},
          Bad{"huge vertex", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", ":2:"},
          Bad{"overflowing triangle", "v -3e38 -3e38 0\nv 3e38 -3e38 0\nv 0 3e38 0\nf 1 2 3\n",
              "overflow"},
          Bad{"only degenerate", "v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\nf 1 1 2\n", "degenerate"}}) {
        std::string file = workDir() + "/bad_mesh.obj";
        writeText(file, b.obj);
        std::string cam =
            cameraXml({0.5f, 0.5f, 3}, {0.5f, 0.5f, 0}, {0, 1, 0}, 40, 8, 8, 1e-3f, 100);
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
    std::string cam =
        cameraXml({0.5f, 0.5f, 3}, {0.5f, 0.5f, 0}, {0, 1, 0}, 40, 24, 24, 1e-3f, 100);
    auto sceneWith = [&](bool degenerate) {
        std::string recv = quad + "f 1 2 3\nf 1 3 4\n";
        std::string lite = "v 0.2 0.2 1\nv 0.8 0.2 1\nv 0.8 0.8 1\nv 0.2 0.8 1\nf 1 3 2\nf 1 4 3\n";
        if (degenerate) {
            recv += "v 0.5 0.5 0\nf 1 1 2\nf 1 3 5\nf 2 2 2\n";  // repeated, collinear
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
