#include "scenes.h"

#include <fmt/format.h>

#include <cmath>

namespace stab {

std::string meshXml(const std::string& file, const std::string& bsdf, const std::string& emitter) {
    return fmt::format(
        "  <mesh type=\"obj\">\n    <string name=\"filename\" value=\"{}\"/>\n{}{}  </mesh>\n",
        file, bsdf, emitter);
}

std::string integratorXml(const std::string& name) {
    if (name != "path_guided") return name;
    return "<integrator type=\"path_guided\"><float name=\"minGain\" value=\"0\"/></integrator>";
}

std::string sceneXml(const std::string& integrator, int spp, const std::string& camera,
                     const std::string& body) {
    // A full <integrator> element may be passed instead of a bare plugin name.
    std::string integ = integrator.rfind("<", 0) == 0
                            ? integrator
                            : fmt::format("<integrator type=\"{}\"/>", integrator);
    return fmt::format(
        "<scene>\n  {}\n  <sampler type=\"independent\">\n"
        "    <integer name=\"sampleCount\" value=\"{}\"/>\n  </sampler>\n{}{}</scene>\n",
        integ, spp, camera, body);
}

std::string cameraXml(Point3f o, Point3f t, Vector3f up, float fov, int w, int h, float nearClip,
                      float farClip) {
    return fmt::format(
        "  <camera type=\"perspective\">\n    <float name=\"fov\" value=\"{}\"/>\n"
        "    <integer name=\"width\" value=\"{}\"/>\n    <integer name=\"height\" value=\"{}\"/>\n"
        "    <float name=\"nearClip\" value=\"{}\"/>\n    <float name=\"farClip\" value=\"{}\"/>\n"
        "    <transform name=\"toWorld\">\n      <lookat origin=\"{}\" target=\"{}\" up=\"{}\"/>\n"
        "    </transform>\n    <rfilter type=\"box\"/>\n  </camera>\n",
        fmtf(fov), w, h, fmtf(nearClip), fmtf(farClip), vec(o), vec(t), vec(up));
}

std::string diffuse(float a) { return diffuseRGB(Vector3f(a, a, a)); }
std::string diffuseRGB(Vector3f a) {
    return fmt::format("    <bsdf type=\"diffuse\"><color name=\"albedo\" value=\"{}\"/></bsdf>\n",
                       vec(a));
}
std::string areaLight(float L) {
    return fmt::format(
        "    <emitter type=\"area\"><color name=\"radiance\" value=\"{0},{0},{0}\"/></emitter>\n",
        fmtf(L));
}

MeshData cube(Point3f c, Vector3f h, float rotYDeg, bool inward) {
    float a = float(rotYDeg * M_PI / 180);
    auto rot = [&](Vector3f v) {
        return Vector3f(std::cos(a) * v.x + std::sin(a) * v.z, v.y,
                        -std::sin(a) * v.x + std::cos(a) * v.z);
    };
    MeshData m;
    const Vector3f axes[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (int ax = 0; ax < 3; ++ax)
        for (float sgn : {1.0f, -1.0f}) {
            Vector3f N = axes[ax] * sgn, U = axes[(ax + 1) % 3] * sgn, V = axes[(ax + 2) % 3];
            auto P = [&](float u, float v) {
                Vector3f l = N * 1.0f + U * u + V * v;
                return c + rot(Vector3f(l.x * h.x, l.y * h.y, l.z * h.z));
            };
            m.addQuad(P(-1, -1), P(1, -1), P(1, 1), P(-1, 1));  // U x V = N: outward
        }
    return inward ? m.flipped() : m;
}

MeshData uvSphere(Point3f c, float r) {
    const int nu = 48, nv = 24;
    MeshData m;
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i < nu; ++i) {
            double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
            m.p.push_back(c + Point3f(float(std::sin(th) * std::cos(ph)),
                                      float(std::sin(th) * std::sin(ph)), float(std::cos(th))) *
                                  r);
        }
    auto id = [&](int i, int j) { return uint32_t(j * nu + (i % nu)); };
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            if (j > 0) m.f.push_back({id(i, j), id(i, j + 1), id(i + 1, j)});
            if (j + 1 < nv) m.f.push_back({id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)});
        }
    return m;
}

std::string cornellBox(const std::string& name, const BoxOptions& o) {
    MeshData white, red, green, light;
    white.addQuad({0, 0, 0}, {0, 0, 1}, {1, 0, 1}, {1, 0, 0});  // floor, +y
    white.addQuad({0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1});  // ceiling, -y
    white.addQuad({0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0});  // back, +z
    white.append(cube({0.35f, 0.3f, 0.4f}, {0.15f, 0.3f, 0.15f}, 20));
    red.addQuad({0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1});    // left, +x
    green.addQuad({1, 0, 0}, {1, 0, 1}, {1, 1, 1}, {1, 1, 0});  // right, -x
    light.addQuad({0.35f, 0.99f, 0.35f}, {0.65f, 0.99f, 0.35f}, {0.65f, 0.99f, 0.65f},
                  {0.35f, 0.99f, 0.65f});  // -y
    // Snap every coordinate to 1/1024 so that the box translated by 1e4 (where the float
    // spacing is 2^-10) is exactly the same geometry, not one rounded by up to 5e-4.
    auto snap = [](MeshData& m) {
        for (Point3f& q : m.p)
            q = Point3f(std::round(q.x * 1024) / 1024, std::round(q.y * 1024) / 1024,
                        std::round(q.z * 1024) / 1024);
    };
    for (MeshData* m : {&white, &red, &green, &light}) snap(*m);
    std::string body;
    auto emit = [&](MeshData m, const std::string& part, const std::string& bsdf,
                    const std::string& em) {
        m = m.transformed(o.scale, o.translate);
        // Normals from the intended (room-facing) winding, before any flip.
        if (o.normals) m.setFaceNormals();
        if (o.flipWinding) m = m.flipped();
        std::string file = name + "_" + part + ".obj";
        writeObj(workDir() + "/" + file, m);
        body += meshXml(file, bsdf, em);
    };
    emit(white, "white", diffuse(0.75f), "");
    emit(red, "red", diffuseRGB({0.7f, 0.1f, 0.1f}), "");
    emit(green, "green", diffuseRGB({0.1f, 0.7f, 0.1f}), "");
    emit(light, "light", diffuse(0.0f), areaLight(10));
    if (o.sphereIOR > 0) {
        MeshData sph = uvSphere({0.7f, 0.2f, 0.7f}, 0.2f);
        snap(sph);
        emit(sph, "sphere",
             fmt::format("    <bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"{}\"/>"
                         "<float name=\"extIOR\" value=\"1\"/></bsdf>\n",
                         fmtf(o.sphereIOR)),
             "");
    }
    auto P = [&](Point3f p) { return p * o.scale + o.translate; };
    std::string cam = cameraXml(P({0.5f, 0.5f, 2.375f}), P({0.5f, 0.5f, 0}), {0, 1, 0}, 40, o.size,
                                o.size, 1e-3f * o.scale, 100 * o.scale);
    return sceneXml(o.integrator, o.spp, cam, body);
}

}  // namespace stab
