/* Plugin `obj` (mesh): a Wavefront OBJ triangle mesh.
 *
 * Parameters:
 *   string    filename  path of the .obj file, relative to the scene file's folder
 *   transform toWorld   object-to-world transform applied to positions and normals
 *
 * Understood statements: v, vt, vn, f (triangles or polygons, fan-triangulated; the forms
 * v, v/vt, v//vn, v/vt/vn; negative, relative indices). Grouping and material statements are
 * ignored. Any malformed line is an error naming file and line.
 *
 * Hand-written rather than tinyobjloader: that loader is lenient by design (it skips or clamps
 * bad indices) and reports no line numbers, while a farm must reject a bad mesh at submit
 * time with the exact place to fix.
 */
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include "tessera/render/core/error.h"
#include "tessera/render/geometry/mesh.h"
#include "tessera/render/scene/resolver.h"

namespace tessera {

namespace {

struct VertexKey {
    int p, t, n;
    bool operator==(const VertexKey& o) const { return p == o.p && t == o.t && n == o.n; }
};
// The distinct (position, texture, normal) triples of the file's face corners, numbered in
// order of first appearance. Open addressing over the vertex numbers (4 bytes a slot) rather
// than std::unordered_map: the map's node per vertex and bucket per corner were most of the
// loader's peak memory and stayed behind, fragmented, in the worker's heap.
class VertexTable {
public:
    uint32_t insert(const VertexKey& k) {
        if (4 * (keys_.size() + 1) > 3 * slots_.size()) grow();
        size_t i = hash(k) & mask_;
        for (; slots_[i] != 0; i = (i + 1) & mask_)
            if (keys_[slots_[i] - 1] == k) return slots_[i] - 1;
        keys_.push_back(k);
        slots_[i] = uint32_t(keys_.size());
        return slots_[i] - 1;
    }
    const std::vector<VertexKey>& keys() const { return keys_; }
    std::vector<VertexKey> takeKeys() {
        std::vector<uint32_t>().swap(slots_);
        return std::move(keys_);
    }

private:
    static size_t hash(const VertexKey& k) {
        uint64_t h = uint64_t(uint32_t(k.p)) * 0x9e3779b97f4a7c15ULL;
        h ^= uint64_t(uint32_t(k.t)) * 0xc2b2ae3d27d4eb4fULL + (h << 6);
        h ^= uint64_t(uint32_t(k.n)) * 0x165667b19e3779f9ULL + (h >> 2);
        h ^= h >> 33;  // the low bits index the table: fold the high ones in
        h *= 0xff51afd7ed558ccdULL;
        h ^= h >> 33;
        return size_t(h);
    }
    void grow() {
        if (keys_.size() >= 0xfffffffeu) throwError("OBJ mesh has too many vertices");
        std::vector<uint32_t>().swap(slots_);  // free before allocating the larger table
        slots_.assign(std::max<size_t>(1024, 2 * capacity_), 0);
        capacity_ = slots_.size();
        mask_ = capacity_ - 1;
        for (size_t v = 0; v < keys_.size(); ++v) {
            size_t i = hash(keys_[v]) & mask_;
            while (slots_[i] != 0) i = (i + 1) & mask_;
            slots_[i] = uint32_t(v + 1);
        }
    }
    std::vector<VertexKey> keys_;
    std::vector<uint32_t> slots_;  // vertex number + 1; 0 is empty
    size_t capacity_ = 0, mask_ = 0;
};

std::string_view nextToken(std::string_view& s) {
    size_t b = s.find_first_not_of(" \t\r");
    if (b == std::string_view::npos) {
        s = {};
        return {};
    }
    size_t e = s.find_first_of(" \t\r", b);
    std::string_view tok = s.substr(b, e == std::string_view::npos ? s.size() - b : e - b);
    s = e == std::string_view::npos ? std::string_view{} : s.substr(e);
    return tok;
}

// What an OBJ file's lines say, read one line at a time: positions (already in world
// space), texture coordinates, normals, the numbered face corners and their triangles.
struct ObjReader {
    const Transform& toWorld;
    std::vector<Point3f> vp;
    std::vector<Point2f> vt;
    std::vector<Normal3f> vn;
    VertexTable verts;
    std::vector<uint32_t> idx;  // three vertex numbers per triangle
    bool allN = true, allT = true, anyN = false, anyT = false;
    SourceLoc loc;
    std::vector<VertexKey> poly;  // the corners of the face being read

    ObjReader(const Transform& t, const std::string& path) : toWorld(t), loc{path, 0, 1} {}

    [[noreturn]] void fail(const std::string& msg) const { throw SceneError(loc, msg); }

    float parseFloat(std::string_view tok, const char* what) const {
        float v = 0;
        if (tok.empty()) fail(fmt::format("missing {} coordinate", what));
        const char* b = tok.data();
        if (*b == '+') ++b;
        auto [ptr, ec] = std::from_chars(b, tok.data() + tok.size(), v);
        if (ec == std::errc::result_out_of_range)
            fail(fmt::format("{} coordinate \"{}\" is out of range", what, printable(tok)));
        if (ec != std::errc() || ptr != tok.data() + tok.size())
            fail(fmt::format("bad {} coordinate \"{}\"", what, printable(tok)));
        if (!std::isfinite(v))
            fail(fmt::format("{} coordinate \"{}\" is not finite", what, printable(tok)));
        return v;
    }

    int parseIndex(std::string_view tok, size_t count, const char* what) const {
        int v = 0;
        auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
        if (ec != std::errc() || ptr != tok.data() + tok.size())
            fail(fmt::format("bad {} index \"{}\"", what, printable(tok)));
        long i = v > 0 ? long(v) - 1 : long(count) + v;
        if (v == 0 || i < 0 || i >= long(count))
            fail(fmt::format("{} index {} is out of range (there are {} so far)", what, v, count));
        return int(i);
    }

    // One line, its number already counted in loc.
    void readLine(std::string_view s) {
        std::string_view cmd = nextToken(s);
        if (cmd.empty() || cmd[0] == '#') return;
        if (cmd == "v") {
            Point3f p;
            p.x = parseFloat(nextToken(s), "vertex");
            p.y = parseFloat(nextToken(s), "vertex");
            p.z = parseFloat(nextToken(s), "vertex");
            vp.push_back(toWorld.point(p));
            if (!vp.back().isFinite()) fail("vertex is not finite after applying toWorld");
        } else if (cmd == "vt") {
            Point2f t;
            t.x = parseFloat(nextToken(s), "texture");
            std::string_view tv = nextToken(s);
            t.y = tv.empty() ? 0.0f : parseFloat(tv, "texture");
            vt.push_back(t);
        } else if (cmd == "vn") {
            Normal3f n;
            n.x = parseFloat(nextToken(s), "normal");
            n.y = parseFloat(nextToken(s), "normal");
            n.z = parseFloat(nextToken(s), "normal");
            vn.push_back(n);
        } else if (cmd == "f") {
            readFace(s);
        } else if (cmd == "o" || cmd == "g" || cmd == "s" || cmd == "usemtl" || cmd == "mtllib" ||
                   cmd == "l" || cmd == "p" || cmd == "vp") {
            return;  // grouping, smoothing, materials, lines, points: not rendered
        } else {
            fail(fmt::format("unknown OBJ statement \"{}\"", printable(cmd)));
        }
    }

    // One corner of a face: v, v/vt, v//vn or v/vt/vn.
    VertexKey readCorner(std::string_view tok) const {
        VertexKey k{-1, -1, -1};
        size_t s1 = tok.find('/');
        k.p = parseIndex(tok.substr(0, s1), vp.size(), "vertex");
        if (s1 != std::string_view::npos) {
            std::string_view rest = tok.substr(s1 + 1);
            size_t s2 = rest.find('/');
            std::string_view ts = rest.substr(0, s2);
            if (!ts.empty()) k.t = parseIndex(ts, vt.size(), "texture");
            if (s2 != std::string_view::npos) {
                std::string_view ns = rest.substr(s2 + 1);
                if (ns.empty()) fail(fmt::format("bad face vertex \"{}\"", printable(tok)));
                k.n = parseIndex(ns, vn.size(), "normal");
            }
        }
        return k;
    }

    // The rest of an "f" line, fan-triangulated.
    void readFace(std::string_view s) {
        poly.clear();
        for (std::string_view tok = nextToken(s); !tok.empty(); tok = nextToken(s))
            poly.push_back(readCorner(tok));
        if (poly.size() < 3)
            fail(fmt::format("a face needs at least 3 vertices, this one has {}", poly.size()));
        // Numbered while parsing, so that no per-corner copy of the keys exists.
        uint32_t first = verts.insert(poly[0]), prev = verts.insert(poly[1]);
        for (size_t i = 2; i < poly.size(); ++i) {
            uint32_t v = verts.insert(poly[i]);
            idx.insert(idx.end(), {first, prev, v});
            prev = v;
        }
        for (const VertexKey& k : poly) {
            allN &= k.n >= 0;
            allT &= k.t >= 0;
            anyN |= k.n >= 0;
            anyT |= k.t >= 0;
        }
    }

    // The distinct vertices, in order of first appearance. Attributes are stored only if
    // every corner has them: a partly normal-mapped mesh would otherwise need a per-triangle
    // flag in the hot path. Corners that differed only by a dropped attribute are then one
    // vertex; numbering the reduced keys in the order of the full ones keeps the order of
    // first appearance.
    std::vector<VertexKey> takeVertices() {
        if (!((anyN && !allN) || (anyT && !allT))) return verts.takeKeys();
        VertexTable reduced;
        std::vector<uint32_t> to;
        to.reserve(verts.keys().size());
        for (VertexKey k : verts.keys()) {
            if (!allN) k.n = -1;
            if (!allT) k.t = -1;
            to.push_back(reduced.insert(k));
        }
        verts = VertexTable();
        for (uint32_t& v : idx) v = to[v];
        return reduced.takeKeys();
    }
};

}  // namespace

class WavefrontOBJ final : public Mesh {
public:
    explicit WavefrontOBJ(const PropertyList& props) {
        std::string name = props.getString("filename");
        Transform toWorld = props.getTransform("toWorld", Transform());
        std::string path = resolveScenePath(props, name);
        load(path, name, toWorld, props.where("filename"));
    }

private:
    void load(const std::string& path, const std::string& shownName, const Transform& toWorld,
              const SourceLoc& refLoc) {
        std::ifstream in(path, std::ios::binary);
        if (!in) throwSceneError(refLoc, "cannot open mesh file \"{}\"", shownName);
        // A folder opens as an empty stream on Linux; say what is wrong with it.
        if (!std::filesystem::is_regular_file(path))
            throwSceneError(refLoc, "cannot open mesh file \"{}\": not a regular file", shownName);

        ObjReader r(toWorld, path);
        std::string line;
        while (std::getline(in, line)) {
            ++r.loc.line;
            r.readLine(line);
        }
        r.loc.line = 0;
        if (r.idx.empty()) throwSceneError(refLoc, "mesh \"{}\" has no faces", shownName);

        storeVertices(r, r.takeVertices());
        keepTriangles(std::move(r.idx), refLoc, shownName);
        if (r.allN) {
            // Zero normals (from a zero-length "vn"): fall back to face normals entirely.
            for (size_t i = 0; i < normals_.size(); i += 3)
                if (normals_[i] == 0 && normals_[i + 1] == 0 && normals_[i + 2] == 0) {
                    normals_.clear();
                    break;
                }
        }
        positions_.push_back(0.0f);  // Embree's 16-byte read of the last vertex (reserved)
        area_ = 0;
        for (uint32_t f = 0; f < triangleCount(); ++f) area_ += triangleArea(f);
    }

    // The vertices' positions, normals and texture coordinates, in the mesh's arrays; the
    // file's own arrays are freed.
    void storeVertices(ObjReader& r, std::vector<VertexKey> keys) {
        const bool allN = r.allN, allT = r.allT;
        positions_.reserve(3 * keys.size() + 1);
        if (allN) normals_.reserve(3 * keys.size());
        if (allT) uvs_.reserve(2 * keys.size());
        for (const VertexKey& k : keys) {
            Point3f p = r.vp[k.p];
            positions_.insert(positions_.end(), {p.x, p.y, p.z});
            if (allN) {
                Normal3f n = normalize(r.toWorld.normal(r.vn[k.n]));
                if (!n.isFinite() || squaredNorm(n) == 0) n = Normal3f(0, 0, 0);
                normals_.insert(normals_.end(), {n.x, n.y, n.z});
            }
            if (allT) uvs_.insert(uvs_.end(), {r.vt[k.t].x, r.vt[k.t].y});
        }
        std::vector<VertexKey>().swap(keys);
        std::vector<Point3f>().swap(r.vp);
        std::vector<Point2f>().swap(r.vt);
        std::vector<Normal3f>().swap(r.vn);
    }

    // The triangles with an area, as the mesh's indices. Zero-area triangles can never be hit
    // meaningfully nor sampled: dropped here so that neither Embree nor the light sampler
    // ever sees one.
    void keepTriangles(std::vector<uint32_t> idx, const SourceLoc& refLoc,
                       const std::string& shownName) {
        size_t kept = 0;
        for (size_t f = 0; f + 2 < idx.size(); f += 3) {
            Point3f a = position(idx[f]), b = position(idx[f + 1]), c = position(idx[f + 2]);
            float area2 = squaredNorm(cross(b - a, c - a));
            // Coordinates near the float limit make the normal overflow: inf or NaN in every
            // shading computation, so refuse the mesh rather than drop a real triangle.
            if (std::isnan(area2) || std::isinf(area2))
                throwSceneError(refLoc,
                                "mesh \"{}\": triangle {} is too large for float arithmetic "
                                "(its normal overflows); scale the mesh down",
                                shownName, f / 3 + 1);
            if (!(area2 > 0)) {
                ++degenerate_;
                continue;
            }
            for (size_t i = 0; i < 3; ++i) idx[kept++] = idx[f + i];  // in place: kept <= f
        }
        idx.resize(kept);
        indices_ = std::move(idx);
        indices_.shrink_to_fit();
        if (indices_.empty())
            throwSceneError(refLoc, "mesh \"{}\" has only degenerate (zero-area) triangles",
                            shownName);
    }

    size_t degenerate_ = 0;

public:
    std::string toString() const override {
        return fmt::format("obj({} vertices, {} triangles, {} degenerate dropped)", vertexCount(),
                           triangleCount(), degenerate_);
    }
};

TESSERA_REGISTER_CLASS(WavefrontOBJ, "obj");

}  // namespace tessera
