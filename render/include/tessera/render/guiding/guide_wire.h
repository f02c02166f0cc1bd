// Guides and statistics as bytes, for a farm: every unit of a training iteration renders with
// the same guide (a job's content-addressed blob, saveGuide), records into statistics of its
// own and returns them (saveStats); the coordinator adds every unit's (addStats) into
// statistics laid out from that guide, learns the next guide (learn, sd_tree.h) and ships it.
// The sums are integers, so the order of the units does not matter: the farm's guide is the
// local render's, bit for bit.
//
// Both formats are little-endian; "varint" is LEB128 (7 bits a byte, low first, no redundant
// high bytes), of at most 64 bits, or 128 for a fixed-point sum (FixedSum's hi·2^64 + lo).
//
// A guide: "TSGD", varint version 1, f32 origin x y z, f32 cube edge (0: none yet), varint
// counts of spatial nodes S, spatial leaves L and directional nodes Q; per spatial node
// varint child0 and child1 as their distance after the node (0: a leaf), varint leaf, u8
// axis; per leaf varint directional root; per directional node 4 varint children as their
// distance after it (0: a leaf cell); per directional node 4 f32 energies; per leaf f32
// total; per leaf f32 fraction.
//
// A unit's statistics: "TSGS", varint version 1, u64 layout digest (GuideStats::layoutDigest),
// varint cells (4 per directional node) and leaves of the layout, varint iteration, varint
// samples, u8 1 and f32 bounds lo x y z, hi x y z (u8 0: no point recorded); varint number of
// leaf entries, each varint leaf (the first) or distance after the previous one, varint
// records, varint fraction records, u8 mask of the nonzero candidate moments, and each of
// those as a 128-bit varint; varint number of cell entries, each varint cell (node * 4 +
// quadrant; the first) or distance after the previous one, and its sum as a 128-bit varint.
// Only leaves with records and cells with a nonzero sum are written.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "tessera/render/guiding/sd_tree.h"

namespace tessera {

// A guide as bytes (a farm job's blob): loadGuide(saveGuide(g)) is g bit for bit.
std::string saveGuide(const Guide& g);
// Throws tessera::Error saying what is wrong for bytes saveGuide did not write (truncated,
// wrong magic/version, indices out of range or not a tree, non-finite or negative energies,
// fractions not 0 or one of kBsdfFractions, sizes that do not agree). Never crashes, never
// allocates more than the bytes could describe.
Guide loadGuide(std::string_view bytes);

// The most guided vertices one path records (path_guided's PathRecord keeps that many).
inline constexpr int kMaxRecordedVertices = 32;
// The most records one path can make: its recorded vertices plus one absorbed record (the
// vertex whose sample ended the path).
inline constexpr uint64_t kMaxRecordsPerPath = uint64_t(kMaxRecordedVertices) + 1;

struct StatsExpectation {
    uint32_t iteration = 0;  // the iteration the unit belongs to
    uint64_t samples = 0;    // paths it traced: its pixels times its samples per pixel
};

// What one unit recorded, sparse: only the cells, leaves and candidate moments it touched,
// as the integers they are, plus its record bounds, the iteration and the number of paths
// traced. Not while paths record into `s`.
std::string saveStats(const GuideStats& s, uint32_t iteration, uint64_t samples);
// Adds a unit's statistics to `into` (laid out from the same guide, GuideStats::next):
// checks everything first and adds nothing if anything is wrong, then throws tessera::Error
// saying what: malformed bytes; a layout of another size or digest (cell or leaf index out
// of range, indices not strictly increasing); another iteration; a sample count other than
// e.samples; more records than e.samples * kMaxRecordsPerPath (per leaf and in all); fraction
// records above records; a cell or moment value above what its leaf's records could sum
// (each record is at most 2^52, i.e. 2^84 in fixed point); a nonzero cell or moment in a leaf
// with no records; non-finite or inverted bounds, or bounds without records; sums that would
// overflow `into`'s. The additions are atomic, as record()'s are, so units may be added from
// several threads at once (the overflow check is then only exact for one at a time).
void addStats(GuideStats& into, std::string_view bytes, const StatsExpectation& e);

}  // namespace tessera
