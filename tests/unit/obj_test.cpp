// OBJ loader: face forms, triangulation, indices, attributes and errors with line numbers.
#include <gtest/gtest.h>

#include "tessera/render/core/transform.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/scene/object.h"
#include "test_util.h"

namespace tessera {
namespace {

using testing::ScratchDir;
using testing::throwsSceneErrorAt;

class ObjTest : public ::testing::Test {
protected:
    std::shared_ptr<Mesh> load(const std::string& text, const Transform* toWorld = nullptr) {
        dir_.write("m.obj", text);
        PropertyList p;
        p.setBaseDir(dir_.path());
        p.setString("filename", "m.obj");
        if (toWorld) p.setTransform("toWorld", *toWorld);
        auto obj = ObjectFactory::create("mesh/obj", p);
        obj->activate();
        return std::static_pointer_cast<Mesh>(obj);
    }
    std::string path() const { return dir_.file("m.obj"); }
    // The triangle's corners, as positions.
    static std::array<Point3f, 3> corners(const Mesh& m, uint32_t f) {
        const uint32_t* t = m.triangle(f);
        return {m.position(t[0]), m.position(t[1]), m.position(t[2])};
    }
    ScratchDir dir_;
};

bool same(const Point3f& a, const Point3f& b) { return norm(a - b) < 1e-6f; }

TEST_F(ObjTest, Triangle) {
    auto m = load("# comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 3\n");
    EXPECT_EQ(m->triangleCount(), 1u);
    EXPECT_EQ(m->vertexCount(), 3u);
    EXPECT_FALSE(m->hasNormals());
    EXPECT_FALSE(m->hasUVs());
    EXPECT_NEAR(m->surfaceArea(), 0.5f, 1e-6f);
}

TEST_F(ObjTest, PolygonsAreFanTriangulated) {
    // A convex pentagon: fan from the first vertex, winding kept.
    auto m = load("v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\nf 1 2 3 4 5\n");
    ASSERT_EQ(m->triangleCount(), 3u);
    Point3f p[5] = {{0, 0, 0}, {2, 0, 0}, {3, 1, 0}, {1, 2, 0}, {-1, 1, 0}};
    for (uint32_t f = 0; f < 3; ++f) {
        auto c = corners(*m, f);
        EXPECT_TRUE(same(c[0], p[0])) << f;
        EXPECT_TRUE(same(c[1], p[f + 1])) << f;
        EXPECT_TRUE(same(c[2], p[f + 2])) << f;
    }
    // Shoelace area of the pentagon.
    EXPECT_NEAR(m->surfaceArea(), 5.0f, 1e-5f);
}

TEST_F(ObjTest, NegativeIndicesAreRelative) {
    auto m = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -4 -3 -1\n");
    ASSERT_EQ(m->triangleCount(), 2u);
    auto c = corners(*m, 1);
    EXPECT_TRUE(same(c[0], Point3f(0, 0, 0)));
    EXPECT_TRUE(same(c[1], Point3f(1, 0, 0)));
    EXPECT_TRUE(same(c[2], Point3f(5, 5, 5)));
}

TEST_F(ObjTest, VertexNormalForm) {
    Transform rot = Transform::rotate(Vec3f(1, 0, 0), 90);
    auto m = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nf 1//1 2//1 3//1\n", &rot);
    ASSERT_TRUE(m->hasNormals());
    EXPECT_FALSE(m->hasUVs());
    for (uint32_t v = 0; v < m->vertexCount(); ++v) {
        // Normalised and rotated with the mesh: +z goes to -y.
        Normal3f n = m->normal(v);
        EXPECT_NEAR(n.x, 0, 1e-6f);
        EXPECT_NEAR(n.y, -1, 1e-6f);
        EXPECT_NEAR(n.z, 0, 1e-6f);
    }
    auto c = corners(*m, 0);
    EXPECT_TRUE(same(c[2], Point3f(0, 0, 1)));
}

TEST_F(ObjTest, TextureCoordinateForms) {
    auto m = load(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.5\nvt 1 0\nvt 0 1\nvn 0 0 1\n"
        "f 1/1 2/2 3/3\nf 1/1/1 2/2/1 3/3/1\n");
    // The two faces differ (normals on one only): normals are dropped for the whole mesh,
    // UVs kept.
    EXPECT_TRUE(m->hasUVs());
    EXPECT_FALSE(m->hasNormals());
    bool found = false;
    for (uint32_t v = 0; v < m->vertexCount(); ++v)
        if (same(m->position(v), Point3f(0, 0, 0))) {
            EXPECT_NEAR(m->uv(v).x, 0.25f, 1e-6f);
            EXPECT_NEAR(m->uv(v).y, 0.5f, 1e-6f);
            found = true;
        }
    EXPECT_TRUE(found);
}

TEST_F(ObjTest, FullForm) {
    auto m = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\n");
    EXPECT_TRUE(m->hasUVs());
    EXPECT_TRUE(m->hasNormals());
}

TEST_F(ObjTest, SharedVerticesAreMerged) {
    auto m = load("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n");
    EXPECT_EQ(m->triangleCount(), 2u);
    EXPECT_EQ(m->vertexCount(), 4u);
}

TEST_F(ObjTest, IgnoredStatements) {
    EXPECT_NO_THROW(
        load("mtllib x.mtl\no obj\ng grp\ns 1\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
}

TEST_F(ObjTest, DegenerateTrianglesAreDropped) {
    auto m = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n");
    EXPECT_EQ(m->triangleCount(), 1u);
    EXPECT_NEAR(m->surfaceArea(), 0.5f, 1e-6f);
    EXPECT_NE(m->toString().find("2 degenerate"), std::string::npos) << m->toString();
}

TEST_F(ObjTest, OnlyDegenerateTrianglesIsAnError) {
    EXPECT_THROW(load("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"), SceneError);
}

TEST_F(ObjTest, NoFacesIsAnError) { EXPECT_THROW(load("v 0 0 0\n"), SceneError); }

TEST_F(ObjTest, MalformedVertexNamesItsLine) {
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0 0\nv 1 0 0\nv 0 1 zero\nf 1 2 3\n"); }, 3,
                                   "bad vertex coordinate \"zero\"", path()));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0\n"); }, 1, "missing vertex coordinate"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0 0\nvn 0 nan 1\n"); }, 2, "normal"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0 1e99\n"); }, 1, "out of range"));
}

TEST_F(ObjTest, MalformedFaceNamesItsLine) {
    const std::string v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(v + "f 1 2\n"); }, 4, "at least 3 vertices"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(v + "f 1 2 x\n"); }, 4, "bad vertex index \"x\""));
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(v + "vn 0 0 1\nf 1// 2//1 3//1\n"); }, 5, "bad face vertex"));
}

TEST_F(ObjTest, OutOfRangeIndices) {
    const std::string v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(v + "f 1 2 4\n"); }, 4, "vertex index 4 is out of range"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(v + "f 0 1 2\n"); }, 4, "out of range"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(v + "f -4 1 2\n"); }, 4, "out of range"));
    EXPECT_TRUE(throwsSceneErrorAt([&] { load(v + "\nf 1/1 2/1 3/1\n"); }, 5,
                                   "texture index 1 is out of range"));
    EXPECT_TRUE(
        throwsSceneErrorAt([&] { load(v + "vn 0 0 1\nf 1//1 2//2 3//1\n"); }, 5, "normal index 2"));
    // A face may refer only to vertices defined before it.
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n"); }, 3,
                                   "out of range"));
}

TEST_F(ObjTest, UnknownStatement) {
    EXPECT_TRUE(throwsSceneErrorAt([&] { load("v 0 0 0\nvx 1 2 3\n"); }, 2,
                                   "unknown OBJ statement \"vx\""));
}

TEST_F(ObjTest, CrlfLineEndings) {
    auto m = load("v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n");
    EXPECT_EQ(m->triangleCount(), 1u);
}

TEST_F(ObjTest, AreaSamplingNeverPicksDegenerateOrMissesTriangles) {
    auto m = load("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 5\nv 3 0 5\nv 0 3 5\nf 1 2 3\nf 4 5 6\n");
    m->buildAreaDistribution();
    EXPECT_NEAR(m->surfaceArea(), 0.5f + 4.5f, 1e-5f);
    int top = 0, n = 2000;
    for (int i = 0; i < n; ++i) {
        MeshSample s = m->samplePosition(Point2f((i + 0.5f) / n, std::fmod(i * 0.618034f, 1.0f)));
        EXPECT_NEAR(s.pdfArea, 1.0f / 5.0f, 1e-6f);
        top += s.p.z > 2.5f;
    }
    // 90% of the area is the z = 5 triangle; with stratified first coordinates the split
    // is exact up to one sample.
    EXPECT_NEAR(top, 0.9 * n, 1.0);
}

}  // namespace
}  // namespace tessera
