// Transforms: the primitives, their order of composition in <transform>, inverses, normals.
#include "tessera/render/core/transform.h"

#include <gtest/gtest.h>

#include "tessera/render/geometry/mesh.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"
#include "test_util.h"

namespace tessera {
namespace {

constexpr float kEps = 1e-5f;

void expectNear(const Vec3f& a, const Vec3f& b, float eps = kEps) {
    EXPECT_NEAR(a.x, b.x, eps) << "x";
    EXPECT_NEAR(a.y, b.y, eps) << "y";
    EXPECT_NEAR(a.z, b.z, eps) << "z";
}

TEST(Transform, Translate) {
    Transform t = Transform::translate(Vec3f(1, 2, 3));
    expectNear(t.point(Point3f(1, 1, 1)), Point3f(2, 3, 4));
    // Directions ignore translation.
    expectNear(t.vector(Vector3f(1, 1, 1)), Vector3f(1, 1, 1));
}

TEST(Transform, Scale) {
    Transform t = Transform::scale(Vec3f(2, -1, 0.5f));
    expectNear(t.point(Point3f(1, 2, 4)), Point3f(2, -2, 2));
    EXPECT_TRUE(t.flipsHandedness());
    EXPECT_FALSE(Transform::scale(Vec3f(2, 2, 2)).flipsHandedness());
}

TEST(Transform, RotateIsRightHandedInDegrees) {
    Transform rz = Transform::rotate(Vec3f(0, 0, 1), 90);
    expectNear(rz.vector(Vector3f(1, 0, 0)), Vector3f(0, 1, 0));
    expectNear(rz.vector(Vector3f(0, 1, 0)), Vector3f(-1, 0, 0));
    Transform rx = Transform::rotate(Vec3f(1, 0, 0), 90);
    expectNear(rx.vector(Vector3f(0, 1, 0)), Vector3f(0, 0, 1));
    // The axis need not be normalised.
    Transform ry = Transform::rotate(Vec3f(0, 5, 0), 180);
    expectNear(ry.vector(Vector3f(1, 0, 0)), Vector3f(-1, 0, 0));
    // Arbitrary axis: (1,1,1) by 120 degrees cycles the coordinate axes.
    Transform r3 = Transform::rotate(Vec3f(1, 1, 1), 120);
    expectNear(r3.vector(Vector3f(1, 0, 0)), Vector3f(0, 1, 0));
}

TEST(Transform, LookAtFollowsNori) {
    Transform t;
    ASSERT_TRUE(Transform::lookAt(Vec3f(1, 2, 3), Vec3f(1, 2, 10), Vec3f(0, 1, 0), t));
    expectNear(t.point(Point3f(0, 0, 0)), Point3f(1, 2, 3));
    expectNear(t.vector(Vector3f(0, 0, 1)), Vector3f(0, 0, 1));
    expectNear(t.vector(Vector3f(0, 1, 0)), Vector3f(0, 1, 0));
    // x = up x dir.
    expectNear(t.vector(Vector3f(1, 0, 0)), Vector3f(1, 0, 0));

    ASSERT_TRUE(Transform::lookAt(Vec3f(0, 0, 0), Vec3f(5, 0, 0), Vec3f(0, 0, 1), t));
    expectNear(t.vector(Vector3f(0, 0, 1)), Vector3f(1, 0, 0));
    expectNear(t.vector(Vector3f(1, 0, 0)), Vector3f(0, 1, 0));
    expectNear(t.vector(Vector3f(0, 1, 0)), Vector3f(0, 0, 1));

    // An up vector not perpendicular to the view direction is orthogonalised.
    ASSERT_TRUE(Transform::lookAt(Vec3f(0, 0, 0), Vec3f(0, 0, -1), Vec3f(0, 1, 1), t));
    expectNear(t.vector(Vector3f(0, 1, 0)), Vector3f(0, 1, 0));
    expectNear(t.vector(Vector3f(0, 0, 1)), Vector3f(0, 0, -1));
}

TEST(Transform, LookAtDegenerateFails) {
    Transform t;
    EXPECT_FALSE(Transform::lookAt(Vec3f(1, 1, 1), Vec3f(1, 1, 1), Vec3f(0, 1, 0), t));
    EXPECT_FALSE(Transform::lookAt(Vec3f(0, 0, 0), Vec3f(0, 3, 0), Vec3f(0, 1, 0), t));
}

TEST(Transform, MatrixIsRowMajor) {
    Matrix4f m = Matrix4f::identity();
    m.m[0][3] = 5;
    m.m[1][3] = 6;
    m.m[2][3] = 7;
    m.m[0][1] = 2;  // x += 2y
    Transform t;
    ASSERT_TRUE(Transform::fromMatrix(m, t));
    expectNear(t.point(Point3f(1, 1, 1)), Point3f(8, 7, 8));
    Matrix4f singular{};
    EXPECT_FALSE(Transform::fromMatrix(singular, t));
}

TEST(Transform, InverseUndoes) {
    Transform t = Transform::translate(Vec3f(1, -2, 3)) * Transform::rotate(Vec3f(1, 2, 3), 37) *
                  Transform::scale(Vec3f(2, 3, 0.25f));
    Point3f p(0.3f, -1.2f, 4.5f);
    expectNear(t.inverse().point(t.point(p)), p, 1e-4f);
    expectNear(t.point(t.inverse().point(p)), p, 1e-4f);
    Matrix4f id = t.matrix() * t.inverseMatrix();
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) EXPECT_NEAR(id.m[i][j], i == j ? 1.0 : 0.0, 1e-9);
    Matrix4f inv;
    ASSERT_TRUE(t.matrix().inverse(inv));
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) EXPECT_NEAR(inv.m[i][j], t.inverseMatrix().m[i][j], 1e-9);
}

TEST(Transform, CompositionOrder) {
    // (A * B)(p) = A(B(p)).
    Transform a = Transform::translate(Vec3f(1, 0, 0)), b = Transform::scale(Vec3f(2, 2, 2));
    expectNear((a * b).point(Point3f(1, 1, 1)), Point3f(3, 2, 2));
    expectNear((b * a).point(Point3f(1, 1, 1)), Point3f(4, 2, 2));
}

TEST(Transform, NormalsStayPerpendicularUnderNonUniformScale) {
    Transform t = Transform::rotate(Vec3f(0, 1, 0), 30) * Transform::scale(Vec3f(1, 4, 0.5f));
    Vector3f tangent(1, -1, 0);
    Normal3f n(1, 1, 0);
    EXPECT_NEAR(dot(t.vector(tangent), t.normal(n)), 0.0f, 1e-5f);
}

// <transform> steps apply in document order: each one left-multiplies. Checked through the
// mesh loader, which applies toWorld to the vertices.
TEST(Transform, XmlStepsApplyInDocumentOrder) {
    testing::ScratchDir dir;
    dir.write("tri.obj", "v 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n");
    auto loadMesh = [&](const std::string& steps) {
        std::string xml =
            "<scene>\n<integrator type=\"normals\"/>\n<camera type=\"perspective\"/>\n"
            "<mesh type=\"obj\"><string name=\"filename\" value=\"tri.obj\"/>"
            "<transform name=\"toWorld\">" +
            steps + "</transform></mesh>\n</scene>\n";
        auto scene = std::static_pointer_cast<Scene>(loadSceneString(xml, "t.xml", dir.path()));
        return scene->meshes().at(0);
    };
    // translate then scale: 2 * (p + (1,0,0)).
    auto m1 = loadMesh("<translate value=\"1,0,0\"/><scale value=\"2\"/>");
    std::vector<Point3f> ps1, ps2, ps3;
    for (uint32_t v = 0; v < m1->vertexCount(); ++v) ps1.push_back(m1->position(v));
    auto has = [](const std::vector<Point3f>& ps, Point3f q) {
        for (auto& p : ps)
            if (norm(p - q) < 1e-5f) return true;
        return false;
    };
    EXPECT_TRUE(has(ps1, Point3f(4, 0, 0)));
    EXPECT_TRUE(has(ps1, Point3f(2, 2, 0)));
    EXPECT_TRUE(has(ps1, Point3f(2, 0, 2)));
    // scale then translate: 2p + (1,0,0).
    auto m2 = loadMesh("<scale value=\"2\"/><translate value=\"1 0 0\"/>");
    for (uint32_t v = 0; v < m2->vertexCount(); ++v) ps2.push_back(m2->position(v));
    EXPECT_TRUE(has(ps2, Point3f(3, 0, 0)));
    EXPECT_TRUE(has(ps2, Point3f(1, 2, 0)));
    // rotate about z by 90 then a row-major matrix translating by (0,0,5).
    auto m3 = loadMesh(
        "<rotate axis=\"0,0,1\" angle=\"90\"/>"
        "<matrix value=\"1 0 0 0  0 1 0 0  0 0 1 5  0 0 0 1\"/>");
    for (uint32_t v = 0; v < m3->vertexCount(); ++v) ps3.push_back(m3->position(v));
    EXPECT_TRUE(has(ps3, Point3f(0, 1, 5)));
    EXPECT_TRUE(has(ps3, Point3f(-1, 0, 5)));
    EXPECT_TRUE(has(ps3, Point3f(0, 0, 6)));
}

TEST(Transform, XmlErrors) {
    testing::ScratchDir dir;
    auto load = [&](const std::string& steps) {
        std::string xml =
            "<scene>\n<integrator type=\"normals\"/>\n<camera type=\"perspective\">\n"
            "<transform name=\"toWorld\">\n" +
            steps + "\n</transform></camera>\n</scene>\n";
        loadSceneString(xml, "t.xml", dir.path());
    };
    EXPECT_TRUE(
        testing::throwsSceneErrorAt([&] { load("<matrix value=\"1 2 3\"/>"); }, 5, "16 numbers"));
    EXPECT_TRUE(
        testing::throwsSceneErrorAt([&] { load("<scale value=\"1,0,1\"/>"); }, 5, "singular"));
    EXPECT_TRUE(testing::throwsSceneErrorAt([&] { load("<rotate axis=\"0,0,0\" angle=\"3\"/>"); },
                                            5, "axis"));
    EXPECT_TRUE(testing::throwsSceneErrorAt(
        [&] { load("<lookat origin=\"0,0,0\" target=\"0,0,0\" up=\"0,1,0\"/>"); }, 5,
        "degenerate"));
    EXPECT_TRUE(testing::throwsSceneErrorAt([&] { load("<shear value=\"1\"/>"); }, 5, "shear"));
}

}  // namespace
}  // namespace tessera
