#include "tessera/render/guiding/guide_wire.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "tessera/error.h"

namespace tessera {

// Named, not anonymous: the unity build puts this file beside sd_tree.cpp.
namespace guide_wire {

using u128 = unsigned __int128;

constexpr char kGuideMagic[4] = {'T', 'S', 'G', 'D'};
constexpr char kStatsMagic[4] = {'T', 'S', 'G', 'S'};
constexpr uint64_t kVersion = 1;
constexpr int kRecordBits = 84;  // a record is at most 2^52, in fixed point 2^84

u128 wordsOf(const FixedSum& s) {
    return u128(s.hi.load(std::memory_order_relaxed)) << 64 | s.lo.load(std::memory_order_relaxed);
}

// The most `records` records can sum to, 2^128 - 1 where that is more.
u128 mostOf(uint64_t records) {
    if (records >= (uint64_t(1) << (128 - kRecordBits))) return ~u128(0);
    return u128(records) << kRecordBits;
}

class Writer {
public:
    void raw(const char* p, size_t n) { out.append(p, n); }
    void u8(uint8_t v) { out.push_back(char(v)); }
    void varint(u128 v) {
        while (v >= 0x80) {
            out.push_back(char(uint8_t(v) | 0x80));
            v >>= 7;
        }
        out.push_back(char(uint8_t(v)));
    }
    void u64(uint64_t v) {
        for (int i = 0; i < 8; ++i) out.push_back(char(uint8_t(v >> (8 * i))));
    }
    void f32(float f) {
        uint32_t u;
        std::memcpy(&u, &f, sizeof u);
        for (int i = 0; i < 4; ++i) out.push_back(char(uint8_t(u >> (8 * i))));
    }
    std::string out;
};

// Reads what Writer wrote; every failure throws tessera::Error naming `what` and the field.
class Reader {
public:
    Reader(std::string_view bytes, const char* what) : b_(bytes), what_(what) {}
    size_t left() const { return b_.size() - pos_; }

    template <typename... Args>
    [[noreturn]] void fail(fmt::format_string<Args...> f, Args&&... args) const {
        throw Error(std::string(what_) + ": " + fmt::format(f, std::forward<Args>(args)...));
    }

    void need(size_t n, const char* field) const {
        if (left() < n) fail("truncated in {} (at byte {} of {})", field, pos_, b_.size());
    }
    uint8_t u8(const char* field) {
        need(1, field);
        return uint8_t(b_[pos_++]);
    }
    u128 varint(const char* field, int bits = 64) {
        u128 v = 0;
        for (int shift = 0;; shift += 7) {
            if (shift >= bits) fail("{} is longer than {} bits", field, bits);
            const uint8_t byte = u8(field);
            const uint8_t low = byte & 0x7f;
            if (bits - shift < 7 && (low >> (bits - shift)) != 0)
                fail("{} is longer than {} bits", field, bits);
            v |= u128(low) << shift;
            if (!(byte & 0x80)) {
                if (byte == 0 && shift > 0) fail("{} has a redundant high byte", field);
                return v;
            }
        }
    }
    uint64_t u64v(const char* field) { return uint64_t(varint(field, 64)); }
    uint64_t u64(const char* field) {
        need(8, field);
        uint64_t v = 0;
        for (int i = 0; i < 8; ++i) v |= uint64_t(uint8_t(b_[pos_++])) << (8 * i);
        return v;
    }
    float f32(const char* field) {
        need(4, field);
        uint32_t u = 0;
        for (int i = 0; i < 4; ++i) u |= uint32_t(uint8_t(b_[pos_++])) << (8 * i);
        float f;
        std::memcpy(&f, &u, sizeof f);
        return f;
    }
    void header(const char (&magic)[4]) {
        need(4, "the magic number");
        if (std::memcmp(b_.data(), magic, 4) != 0)
            fail("not {} (magic {:?})", what_, std::string(b_.substr(0, 4)));
        pos_ = 4;
        const uint64_t version = u64v("the version");
        if (version != kVersion) fail("version {} (this build reads {})", version, kVersion);
    }
    // A count of things that take at least `each` bytes: refused unless the bytes left can
    // hold them, so nothing allocates more than the bytes describe.
    uint64_t count(const char* field, uint64_t each) {
        const uint64_t n = u64v(field);
        if (n > left() / each) fail("{} {} is more than the {} bytes left hold", field, n, left());
        return n;
    }
    void end() const {
        if (left() != 0) fail("{} bytes after the end", left());
    }

private:
    std::string_view b_;
    size_t pos_ = 0;
    const char* what_;
};

// ---- Guides

void writeGuide(Writer& w, const Guide& g) {
    const SDLayout& L = g.layout();
    w.raw(kGuideMagic, 4);
    w.varint(kVersion);
    w.f32(L.origin.x), w.f32(L.origin.y), w.f32(L.origin.z), w.f32(L.size);
    w.varint(L.space.size()), w.varint(L.leafRoot.size()), w.varint(L.quad.size());
    for (size_t i = 0; i < L.space.size(); ++i) {
        const SDLayout::SpaceNode& n = L.space[i];
        for (uint32_t c : n.child) w.varint(c ? c - i : 0);
        w.varint(n.leaf);
        w.u8(n.axis);
    }
    for (uint32_t r : L.leafRoot) w.varint(r);
    for (size_t i = 0; i < L.quad.size(); ++i)
        for (uint32_t c : L.quad[i]) w.varint(c ? c - i : 0);
    for (const auto& e : g.energies())
        for (float v : e) w.f32(v);
    for (float t : g.totals()) w.f32(t);
    for (float f : g.fractions()) w.f32(f);
}

// A child index stored as its distance after node `i` of `n`.
uint32_t childAt(Reader& r, size_t i, size_t n, const char* field) {
    const uint64_t d = r.u64v(field);
    if (d == 0) return 0;
    if (d >= n - i) r.fail("{} of node {} is past the {} nodes", field, i, n);
    return uint32_t(i + d);
}

void readSpace(Reader& r, SDLayout& L, size_t nodes, size_t leaves) {
    L.space.resize(nodes);
    for (size_t i = 0; i < nodes; ++i) {
        SDLayout::SpaceNode& n = L.space[i];
        n.child[0] = childAt(r, i, nodes, "a spatial child");
        n.child[1] = childAt(r, i, nodes, "a spatial child");
        const uint64_t leaf = r.u64v("a spatial leaf");
        if (leaf >= leaves) r.fail("spatial node {} has leaf {} of {}", i, leaf, leaves);
        n.leaf = uint32_t(leaf);
        n.axis = r.u8("an axis");
        if (n.axis > 2) r.fail("spatial node {} splits along axis {}", i, n.axis);
    }
}

// The spatial nodes form one tree from node 0 (children come after their parent, so each
// node but the root having one parent makes it a tree) whose leaves are the leaf numbers,
// each once.
void checkSpaceTree(const Reader& r, const SDLayout& L) {
    const size_t nodes = L.space.size(), leaves = L.leafRoot.size();
    std::vector<uint8_t> parents(nodes, 0), leafSeen(leaves, 0);
    size_t leafNodes = 0;
    for (size_t i = 0; i < nodes; ++i) {
        const SDLayout::SpaceNode& n = L.space[i];
        if ((n.child[0] == 0) != (n.child[1] == 0)) r.fail("spatial node {} has one child", i);
        if (n.child[0] == 0) {
            ++leafNodes;
            if (leafSeen[n.leaf]++) r.fail("spatial leaf {} is in the tree twice", n.leaf);
            continue;
        }
        for (uint32_t c : n.child)
            if (parents[c]++) r.fail("spatial node {} has two parents", c);
    }
    for (size_t i = 1; i < nodes; ++i)
        if (!parents[i]) r.fail("spatial node {} is not in the tree", i);
    if (leafNodes != leaves) r.fail("{} spatial leaves, but {} leaf nodes", leaves, leafNodes);
}

// Every directional node is a leaf's root or the child of exactly one node (which comes
// before it): each leaf's tree is a tree, and no two share a node.
void readQuad(Reader& r, SDLayout& L, size_t nodes) {
    const size_t leaves = L.leafRoot.size();
    std::vector<uint8_t> owner(nodes, 0);  // 1: a child, 2: a root
    for (size_t l = 0; l < leaves; ++l) {
        const uint64_t root = r.u64v("a directional root");
        if (root >= nodes) r.fail("leaf {} has root {} of {} nodes", l, root, nodes);
        if (owner[root]) r.fail("directional node {} is the root of two leaves", root);
        owner[root] = 2;
        L.leafRoot[l] = uint32_t(root);
    }
    L.quad.resize(nodes);
    for (size_t i = 0; i < nodes; ++i)
        for (uint32_t& c : L.quad[i]) {
            c = childAt(r, i, nodes, "a directional child");
            if (c && owner[c])
                r.fail("directional node {} is {}", c,
                       owner[c] == 2 ? "a root and a child" : "a child twice");
            if (c) owner[c] = 1;
        }
    for (size_t i = 0; i < nodes; ++i)
        if (!owner[i]) r.fail("directional node {} is in no leaf's tree", i);
}

bool isFraction(float f) {
    if (f == 0) return true;
    return std::find(std::begin(kBsdfFractions), std::end(kBsdfFractions), f) !=
           std::end(kBsdfFractions);
}

float energyAt(Reader& r, const char* field, size_t i) {
    const float v = r.f32(field);
    if (!(std::isfinite(v) && v >= 0)) r.fail("{} of {} is {}", field, i, v);
    return v;
}

}  // namespace guide_wire

std::string saveGuide(const Guide& g) {
    guide_wire::Writer w;
    guide_wire::writeGuide(w, g);
    return std::move(w.out);
}

Guide loadGuide(std::string_view bytes) {
    using namespace guide_wire;
    Reader r(bytes, "guide");
    r.header(kGuideMagic);
    Guide g;
    SDLayout& L = g.layout_;
    L.origin.x = r.f32("the origin"), L.origin.y = r.f32("the origin");
    L.origin.z = r.f32("the origin"), L.size = r.f32("the cube's edge");
    if (!(std::isfinite(L.origin.x) && std::isfinite(L.origin.y) && std::isfinite(L.origin.z)))
        r.fail("the origin is not finite");
    if (!(std::isfinite(L.size) && L.size >= 0)) r.fail("the cube's edge is {}", L.size);
    // The least each takes: a spatial node 4 bytes, a leaf 9, a directional node 20.
    const uint64_t spaceNodes = r.count("the spatial node count", 4);
    const uint64_t leaves = r.count("the leaf count", 9);
    const uint64_t quadNodes = r.count("the directional node count", 20);
    if (spaceNodes * 4 + leaves * 9 + quadNodes * 20 > r.left())
        r.fail("{} spatial nodes, {} leaves and {} directional nodes are more than {} bytes hold",
               spaceNodes, leaves, quadNodes, r.left());
    if (spaceNodes == 0 || leaves == 0) r.fail("no spatial tree");
    if (spaceNodes != 2 * leaves - 1)
        r.fail("{} spatial nodes do not make a binary tree of {} leaves", spaceNodes, leaves);
    if (spaceNodes > UINT32_MAX) r.fail("{} spatial nodes", spaceNodes);
    if (quadNodes < leaves || quadNodes > UINT32_MAX)
        r.fail("{} directional nodes for {} leaves", quadNodes, leaves);
    L.leafRoot.resize(leaves);
    readSpace(r, L, spaceNodes, leaves);
    checkSpaceTree(r, L);
    readQuad(r, L, quadNodes);
    g.energy_.resize(quadNodes);
    for (size_t i = 0; i < quadNodes; ++i)
        for (float& e : g.energy_[i]) e = energyAt(r, "the energy of directional node", i);
    g.total_.resize(leaves);
    for (size_t l = 0; l < leaves; ++l) g.total_[l] = energyAt(r, "the total of leaf", l);
    g.fraction_.resize(leaves);
    for (size_t l = 0; l < leaves; ++l) {
        g.fraction_[l] = r.f32("a fraction");
        if (!isFraction(g.fraction_[l])) r.fail("leaf {} has fraction {}", l, g.fraction_[l]);
    }
    r.end();
    g.setLearnt();
    return g;
}

namespace guide_wire {

// ---- Statistics

struct LeafEntry {
    uint32_t leaf = 0;
    uint64_t records = 0, fractionRecords = 0;
    uint8_t mask = 0;  // the nonzero moments
    u128 moments[kFractions] = {};
};

struct CellEntry {
    uint64_t cell = 0;
    u128 value = 0;
};

struct UnitStats {
    uint64_t digest = 0, cells = 0, leaves = 0, iteration = 0, samples = 0;
    bool hasBounds = false;
    float lo[3] = {}, hi[3] = {};
    std::vector<LeafEntry> leafEntries;
    std::vector<CellEntry> cellEntries;
};

void writeStats(Writer& w, const GuideStats& s, uint32_t iteration, uint64_t samples) {
    const SDLayout& L = s.layout();
    const size_t cells = L.quad.size() * 4, leaves = L.leafRoot.size();
    w.raw(kStatsMagic, 4);
    w.varint(kVersion);
    w.u64(s.layoutDigest());
    w.varint(cells), w.varint(leaves), w.varint(iteration), w.varint(samples);
    w.u8(s.hasBounds());
    if (s.hasBounds()) {
        const Point3f lo = s.boundsLo(), hi = s.boundsHi();
        for (float v : {lo.x, lo.y, lo.z, hi.x, hi.y, hi.z}) w.f32(v);
    }
    std::vector<uint32_t> touched;
    for (uint32_t l = 0; l < leaves; ++l) {
        bool any = s.records(l) || s.fractionRecords(l);
        for (int k = 0; k < kFractions; ++k) any = any || !s.moment(l, k).isZero();
        if (any) touched.push_back(l);
    }
    w.varint(touched.size());
    for (size_t i = 0; i < touched.size(); ++i) {
        const uint32_t l = touched[i];
        w.varint(i ? l - touched[i - 1] : l);
        w.varint(s.records(l)), w.varint(s.fractionRecords(l));
        uint8_t mask = 0;
        for (int k = 0; k < kFractions; ++k)
            if (!s.moment(l, k).isZero()) mask |= uint8_t(1u << k);
        w.u8(mask);
        for (int k = 0; k < kFractions; ++k)
            if (mask & (1u << k)) w.varint(wordsOf(s.moment(l, k)));
    }
    size_t nonzero = 0;
    for (size_t c = 0; c < cells; ++c) nonzero += !s.cellSum(c).isZero();
    w.varint(nonzero);
    size_t prev = 0;
    bool first = true;
    for (size_t c = 0; c < cells; ++c) {
        if (s.cellSum(c).isZero()) continue;
        w.varint(first ? c : c - prev);
        w.varint(wordsOf(s.cellSum(c)));
        prev = c, first = false;
    }
}

// Index i of a strictly increasing sequence below `n`, stored as its distance after `prev`
// (the first as itself).
uint64_t indexAt(Reader& r, const char* field, bool first, uint64_t prev, uint64_t n) {
    const uint64_t d = r.u64v(field);
    if (!first && d == 0) r.fail("{} {} again: indices not strictly increasing", field, prev);
    if (d >= n || (!first && d >= n - prev))
        r.fail("{} {} out of range: the layout has {}", field, first ? d : u128(prev) + d, n);
    return first ? d : prev + d;
}

void readHeader(Reader& r, UnitStats& u) {
    r.header(kStatsMagic);
    u.digest = r.u64("the layout digest");
    u.cells = r.u64v("the cell count"), u.leaves = r.u64v("the leaf count");
    u.iteration = r.u64v("the iteration"), u.samples = r.u64v("the sample count");
    const uint8_t bounds = r.u8("the bounds flag");
    if (bounds > 1) r.fail("bounds flag {}", bounds);
    u.hasBounds = bounds == 1;
    if (u.hasBounds) {
        for (float& v : u.lo) v = r.f32("the bounds");
        for (float& v : u.hi) v = r.f32("the bounds");
    }
}

// Parses the bytes, against a layout of `cells` cells and `leaves` leaves.
UnitStats readStats(Reader& r, uint64_t cells, uint64_t leaves) {
    UnitStats u;
    readHeader(r, u);
    if (u.cells != cells || u.leaves != leaves)
        r.fail("laid out for {} cells and {} leaves, not {} and {}", u.cells, u.leaves, cells,
               leaves);
    u.leafEntries.resize(r.count("the leaf entry count", 4));
    for (size_t i = 0; i < u.leafEntries.size(); ++i) {
        LeafEntry& e = u.leafEntries[i];
        e.leaf = uint32_t(indexAt(r, "leaf", i == 0, i ? u.leafEntries[i - 1].leaf : 0, leaves));
        e.records = r.u64v("a record count"), e.fractionRecords = r.u64v("a fraction count");
        e.mask = r.u8("a moment mask");
        if (e.mask >> kFractions) r.fail("moment mask {:#x} of leaf {}", e.mask, e.leaf);
        for (int k = 0; k < kFractions; ++k)
            if (e.mask & (1u << k)) e.moments[k] = r.varint("a moment", 128);
    }
    u.cellEntries.resize(r.count("the cell entry count", 2));
    for (size_t i = 0; i < u.cellEntries.size(); ++i) {
        CellEntry& e = u.cellEntries[i];
        e.cell = indexAt(r, "cell", i == 0, i ? u.cellEntries[i - 1].cell : 0, cells);
        e.value = r.varint("a cell sum", 128);
    }
    r.end();
    return u;
}

void checkBounds(const Reader& r, const UnitStats& u, u128 records) {
    if (!u.hasBounds) return;
    for (int a = 0; a < 3; ++a) {
        if (!(std::isfinite(u.lo[a]) && std::isfinite(u.hi[a])))
            r.fail("bounds [{}, {}] on axis {} are not finite", u.lo[a], u.hi[a], a);
        if (!(u.lo[a] <= u.hi[a]))
            r.fail("bounds [{}, {}] on axis {} are inverted", u.lo[a], u.hi[a], a);
    }
    if (records == 0) r.fail("bounds without records");
}

void checkLeaves(const Reader& r, const UnitStats& u, const StatsExpectation& e) {
    const u128 most = u128(e.samples) * kMaxRecordsPerPath;
    u128 all = 0;
    for (const LeafEntry& l : u.leafEntries) {
        if (l.records > most)
            r.fail("{} records in leaf {}, more than {} paths can make", l.records, l.leaf,
                   e.samples);
        all += l.records;
        if (l.fractionRecords > l.records)
            r.fail("{} fraction records in leaf {} of {} records", l.fractionRecords, l.leaf,
                   l.records);
        for (int k = 0; k < kFractions; ++k) {
            if (l.moments[k] == 0) continue;
            if (l.fractionRecords == 0)
                r.fail("a moment in leaf {}, which has no fraction records", l.leaf);
            if (l.moments[k] > mostOf(l.fractionRecords))
                r.fail("moment {} of leaf {} is above what {} records can sum", k, l.leaf,
                       l.fractionRecords);
        }
    }
    if (all > most) r.fail("{} records in all, more than {} paths can make", all, e.samples);
    checkBounds(r, u, all);
}

// The leaf whose directional tree holds `node`: GuideStats::next lays each leaf's nodes out
// after its root, the leaves in order.
uint32_t leafOfNode(const SDLayout& L, uint32_t node) {
    auto it = std::upper_bound(L.leafRoot.begin(), L.leafRoot.end(), node);
    return uint32_t(it - L.leafRoot.begin()) - 1;
}

void checkCells(const Reader& r, const UnitStats& u, const SDLayout& L) {
    for (const CellEntry& c : u.cellEntries) {
        if (c.value == 0) continue;
        const uint32_t leaf = leafOfNode(L, uint32_t(c.cell / 4));
        auto it = std::lower_bound(u.leafEntries.begin(), u.leafEntries.end(), leaf,
                                   [](const LeafEntry& l, uint32_t v) { return l.leaf < v; });
        const uint64_t records = it != u.leafEntries.end() && it->leaf == leaf ? it->records : 0;
        if (records == 0) r.fail("cell {} has a sum, but its leaf {} no records", c.cell, leaf);
        if (c.value > mostOf(records))
            r.fail("the sum of cell {} is above what the {} records of leaf {} can sum", c.cell,
                   records, leaf);
    }
}

bool overflows(const FixedSum& s, u128 v) { return wordsOf(s) + v < v; }

void addWords(FixedSum& s, u128 v) {
    const uint64_t low = uint64_t(v);
    uint64_t high = uint64_t(v >> 64);
    const uint64_t before = s.lo.fetch_add(low, std::memory_order_relaxed);
    if (before + low < before) ++high;
    if (high) s.hi.fetch_add(high, std::memory_order_relaxed);
}

bool overflows(const std::atomic<uint64_t>& a, uint64_t v) {
    return a.load(std::memory_order_relaxed) + v < v;
}

}  // namespace guide_wire

std::string saveStats(const GuideStats& s, uint32_t iteration, uint64_t samples) {
    guide_wire::Writer w;
    guide_wire::writeStats(w, s, iteration, samples);
    return std::move(w.out);
}

void addStats(GuideStats& into, std::string_view bytes, const StatsExpectation& e) {
    using namespace guide_wire;
    const SDLayout& L = into.layout();
    Reader r(bytes, "guide statistics");
    const UnitStats u = readStats(r, L.quad.size() * 4, L.leafRoot.size());
    if (u.digest != into.layoutDigest())
        r.fail("laid out from another guide (layout digest {:016x}, not {:016x})", u.digest,
               into.layoutDigest());
    if (u.iteration != e.iteration) r.fail("of iteration {}, not {}", u.iteration, e.iteration);
    if (u.samples != e.samples) r.fail("of {} samples, not {}", u.samples, e.samples);
    checkLeaves(r, u, e);
    checkCells(r, u, L);
    for (const LeafEntry& l : u.leafEntries) {
        if (overflows(into.count_[l.leaf], l.records) ||
            overflows(into.fractionRecords_[l.leaf], l.fractionRecords))
            r.fail("the record counts of leaf {} would overflow", l.leaf);
        for (int k = 0; k < kFractions; ++k)
            if (overflows(into.moments_[size_t(l.leaf) * kFractions + k], l.moments[k]))
                r.fail("moment {} of leaf {} would overflow", k, l.leaf);
    }
    for (const CellEntry& c : u.cellEntries)
        if (overflows(into.cells_[c.cell], c.value))
            r.fail("the sum of cell {} would overflow", c.cell);

    // Everything checked: add.
    for (const LeafEntry& l : u.leafEntries) {
        into.count_[l.leaf].fetch_add(l.records, std::memory_order_relaxed);
        into.fractionRecords_[l.leaf].fetch_add(l.fractionRecords, std::memory_order_relaxed);
        for (int k = 0; k < kFractions; ++k)
            if (l.moments[k])
                addWords(into.moments_[size_t(l.leaf) * kFractions + k], l.moments[k]);
    }
    for (const CellEntry& c : u.cellEntries)
        if (c.value) addWords(into.cells_[c.cell], c.value);
    if (u.hasBounds)
        into.extend(Point3f(u.lo[0], u.lo[1], u.lo[2]), Point3f(u.hi[0], u.hi[1], u.hi[2]));
}

}  // namespace tessera
