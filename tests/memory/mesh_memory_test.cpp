// Memory of a loaded mesh: Embree reads the Mesh's own arrays (no second copy of the vertices),
// the OBJ loader leaves nothing but those arrays behind, and its temporaries stay within a
// small multiple of them. The worker's peak RSS is the BVH build's, on top of what the loader
// left; both used to be several times the mesh (docs/performance.md, "Worker memory").
#include <embree3/rtcore.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <sstream>

#include "tessera/render/geometry/accel.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/scene/object.h"
#include "test_util.h"

// Heap bytes through operator new (std::vector, std::string, node containers), current and
// peak. Each block carries its size in a 16-byte header so that delete can subtract it.
namespace {
std::atomic<size_t> gCurrent{0}, gPeak{0};

void* countedAlloc(size_t n) {
    void* p = std::malloc(n + 16);
    if (!p) throw std::bad_alloc();
    *static_cast<size_t*>(p) = n;
    size_t now = gCurrent.fetch_add(n) + n;
    for (size_t peak = gPeak.load(); now > peak && !gPeak.compare_exchange_weak(peak, now);) {
    }
    return static_cast<char*>(p) + 16;
}
void countedFree(void* q) {
    if (!q) return;
    void* p = static_cast<char*>(q) - 16;
    gCurrent.fetch_sub(*static_cast<size_t*>(p));
    std::free(p);
}
}  // namespace

void* operator new(size_t n) { return countedAlloc(n); }
void* operator new[](size_t n) { return countedAlloc(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept {
    try {
        return countedAlloc(n);
    } catch (...) {
        return nullptr;
    }
}
void* operator new[](size_t n, const std::nothrow_t&) noexcept {
    try {
        return countedAlloc(n);
    } catch (...) {
        return nullptr;
    }
}
void operator delete(void* p) noexcept { countedFree(p); }
void operator delete[](void* p) noexcept { countedFree(p); }
void operator delete(void* p, size_t) noexcept { countedFree(p); }
void operator delete[](void* p, size_t) noexcept { countedFree(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { countedFree(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { countedFree(p); }

namespace tessera {
namespace {

using testing::ScratchDir;

// An n x n grid of quads (fan-triangulated by the loader). With `attributes`, every corner
// has a texture coordinate and a normal, and the uvs are cut along the middle column so
// that the vertices there are split in two (different uvs on either side).
std::string gridObj(int n, bool attributes) {
    std::ostringstream s;
    for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) s << "v " << i << ' ' << j << " 0\n";
    if (attributes) {
        for (int j = 0; j <= n; ++j)
            for (int i = 0; i <= n; ++i) s << "vt " << i << ' ' << j << '\n';
        for (int j = 0; j <= n; ++j) s << "vt 1e3 " << j << '\n';  // the seam's other side
        s << "vn 0 0 1\n";
    }
    auto corner = [&](int i, int j, bool rightOfSeam) {
        int v = j * (n + 1) + i + 1;
        if (!attributes) return std::to_string(v);
        int t = (rightOfSeam && i == n / 2) ? (n + 1) * (n + 1) + j + 1 : v;
        return std::to_string(v) + '/' + std::to_string(t) + "/1";
    };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            bool r = i >= n / 2;
            s << "f " << corner(i, j, r) << ' ' << corner(i + 1, j, r) << ' '
              << corner(i + 1, j + 1, r) << ' ' << corner(i, j + 1, r) << '\n';
        }
    return s.str();
}

struct LoadFigures {
    std::shared_ptr<Mesh> mesh;
    size_t peak = 0;      // heap bytes at the loader's peak, above what was there before
    size_t retained = 0;  // heap bytes the loaded mesh holds, everything included
};

LoadFigures loadCounted(const std::string& file) {
    PropertyList p;
    p.setString("filename", file);
    LoadFigures f;
    size_t before = gCurrent.load();
    gPeak = before;
    auto obj = ObjectFactory::create("mesh/obj", p);
    f.peak = gPeak.load() - before;
    f.mesh = std::static_pointer_cast<Mesh>(obj);
    f.retained = gCurrent.load() - before;
    return f;
}

// The arrays a mesh must hold: positions (+1 padding float), indices, and normals and uvs
// when it has them.
size_t arrayBytes(const Mesh& m) {
    size_t v = m.vertexCount();
    return (3 * v + 1) * sizeof(float) + 3 * m.triangleCount() * sizeof(uint32_t) +
           (m.hasNormals() ? 3 * v * sizeof(float) : 0) + (m.hasUVs() ? 2 * v * sizeof(float) : 0);
}

TEST(MeshMemory, ObjLoaderKeepsOnlyTheMeshArrays) {
    ScratchDir dir;
    const int n = 300;  // 90 601 vertices, 180 000 triangles
    std::string file = dir.write("grid.obj", gridObj(n, false));
    LoadFigures f = loadCounted(file);
    const Mesh& m = *f.mesh;
    ASSERT_EQ(m.vertexCount(), size_t(n + 1) * (n + 1));
    ASSERT_EQ(m.triangleCount(), size_t(2) * n * n);
    ASSERT_FALSE(m.hasNormals());
    // No slack in the arrays, and nothing else of the load left on the heap (the Mesh object
    // itself, its name strings and property list are a few KiB).
    EXPECT_EQ(m.memoryBytes(), arrayBytes(m));
    EXPECT_LE(f.retained, arrayBytes(m) + (64 << 10));
    // The loader's temporaries: the file's positions, the distinct corners, their hash table
    // and the growing index array. Before the vertex table replaced a per-corner key array
    // and std::unordered_map, this peak was 8.8x the mesh's arrays; it is 2.6x now.
    EXPECT_LE(f.peak, 4 * arrayBytes(m))
        << "peak " << f.peak << " B for " << arrayBytes(m) << " B of mesh arrays";
}

TEST(MeshMemory, ObjLoaderWithAttributesKeepsOnlyTheMeshArrays) {
    ScratchDir dir;
    const int n = 200;
    std::string file = dir.write("grid.obj", gridObj(n, true));
    LoadFigures f = loadCounted(file);
    const Mesh& m = *f.mesh;
    ASSERT_TRUE(m.hasNormals());
    ASSERT_TRUE(m.hasUVs());
    // The seam splits the middle column of vertices in two.
    ASSERT_EQ(m.vertexCount(), size_t(n + 1) * (n + 1) + (n + 1));
    // Peak: 5.5x before the vertex table, 2.2x now.
    EXPECT_EQ(m.memoryBytes(), arrayBytes(m));
    EXPECT_LE(f.retained, arrayBytes(m) + (64 << 10));
    EXPECT_LE(f.peak, 4 * arrayBytes(m))
        << "peak " << f.peak << " B for " << arrayBytes(m) << " B of mesh arrays";
}

TEST(MeshMemory, EmbreeReadsTheMeshArrays) {
    // A copy inside Embree would be a second set of vertices and indices per worker scene.
    ScratchDir dir;
    std::string file = dir.write("grid.obj", gridObj(4, false));
    PropertyList p;
    p.setString("filename", file);
    auto mesh = std::static_pointer_cast<Mesh>(ObjectFactory::create("mesh/obj", p));
    Accel accel;
    accel.addMesh(mesh.get());
    accel.build();
    RTCGeometry g = rtcGetGeometry(accel.handle(), 0);
    ASSERT_NE(g, nullptr);
    EXPECT_EQ(rtcGetGeometryBufferData(g, RTC_BUFFER_TYPE_VERTEX, 0),
              static_cast<const void*>(mesh->positionData()));
    EXPECT_EQ(rtcGetGeometryBufferData(g, RTC_BUFFER_TYPE_INDEX, 0),
              static_cast<const void*>(mesh->indexData()));
}

}  // namespace
}  // namespace tessera
