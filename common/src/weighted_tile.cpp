#include "tessera/weighted_tile.h"

#include <ImfBoxAttribute.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <libdeflate.h>

#include <bit>
#include <cstring>
#include <iterator>
#include <memory>
#include <new>
#include <vector>

#include "tessera/error.h"

namespace tessera {

void WeightedTile::allocate(const Rect& t, int border, int imageW, int imageH) {
    tile = t;
    imageWidth = imageW;
    imageHeight = imageH;
    region = t.expanded(border).intersect(Rect{0, 0, imageW, imageH});
    rgbw.assign(pixelCount() * 4, 0.0f);
    count.assign(pixelCount(), 0u);
    invalidSamples = 0;
}

namespace {

class MemOStream : public Imf::OStream {
public:
    MemOStream() : Imf::OStream("memory") {}
    void write(const char c[], int n) override {
        if (pos_ + size_t(n) > data_.size()) data_.resize(pos_ + size_t(n));
        std::memcpy(&data_[pos_], c, size_t(n));
        pos_ += size_t(n);
    }
    uint64_t tellp() override { return pos_; }
    void seekp(uint64_t pos) override { pos_ = size_t(pos); }
    std::string data_;

private:
    size_t pos_ = 0;
};

class MemIStream : public Imf::IStream {
public:
    explicit MemIStream(const std::string& d) : Imf::IStream("memory"), d_(d) {}
    bool read(char c[], int n) override {
        // Written so that no sum can wrap: a corrupt offset table seeks anywhere (a seek to
        // near 2^64 would make pos_ + n wrap and read before the buffer).
        if (n < 0 || pos_ > d_.size() || size_t(n) > d_.size() - pos_)
            throw Iex::InputExc("unexpected end of tile data");
        std::memcpy(c, d_.data() + pos_, size_t(n));
        pos_ += size_t(n);
        return pos_ < d_.size();
    }
    uint64_t tellg() override { return pos_; }
    void seekg(uint64_t pos) override { pos_ = size_t(pos); }
    void clear() override {}

private:
    const std::string& d_;
    size_t pos_ = 0;
};

Imath::Box2i box(const Rect& r) {
    return Imath::Box2i(Imath::V2i(r.x0, r.y0), Imath::V2i(r.x1 - 1, r.y1 - 1));
}
Rect rect(const Imath::Box2i& b) { return {b.min.x, b.min.y, b.max.x + 1, b.max.y + 1}; }

uint32_t le32(const unsigned char* p) {
    return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

// What a walk over a tile EXR's header found: the windows, and the values the plain reader
// (readPlainTile) needs, where present with the type that reader expects.
struct TileExrHeaderWalk {
    int win[2][4] = {};  // data window, display window: xmin, ymin, xmax, ymax
    uint32_t version = 0;
    int compression = -1, lineOrder = -1;
    struct Channel {
        std::string name;
        int32_t type = -1, xSampling = 0, ySampling = 0;
    };
    std::vector<Channel> channels;
    bool haveTile = false;
    int tile[4] = {};
    std::string samples, invalid, replicate;
    bool haveSamples = false, haveInvalid = false, haveReplicate = false;
    // Which of the eight attributes every EXR header carries were seen, one bit each.
    unsigned standard = 0;
    size_t end = 0;  // where the header ends: the line offset table
};

// Whether a tile carries attributes of `type` (a channel list aside). OpenEXR reads a typed
// value by its type, not by the declared size: only where the two agree does the walk see
// what OpenEXR will. Hence only the types a worker's tile carries, each checked to fill its
// size exactly.
bool tileAttributeType(const std::string& name, const std::string& type, uint32_t size) {
    static const std::pair<const char*, uint32_t> kFixed[] = {
        {"box2i", 16}, {"compression", 1}, {"lineOrder", 1}, {"float", 4}, {"v2f", 8}};
    bool known = type == "string";
    for (const auto& [t, sz] : kFixed)
        if (type == t) {
            if (size != sz)
                throwError("tile EXR attribute \"{}\" of type {} has {} bytes, not {}",
                           printable(name), t, size, sz);
            known = true;
        }
    return known;
}

// A chlist value of `size` bytes at `pos`. Entries: name, NUL, 16 bytes; a NUL ends the
// list, on the last byte.
std::vector<TileExrHeaderWalk::Channel> readChannelList(const std::string& bytes, size_t pos,
                                                        uint32_t size) {
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    size_t q = pos, end = pos + size;
    std::vector<TileExrHeaderWalk::Channel> list;
    while (q < end && d[q] != 0) {
        size_t z = q;
        while (z < end && d[z] != 0) ++z;
        if (z >= end || z - q > 255 || end - (z + 1) < 16)
            throwError("tile EXR has a malformed channel list");
        list.push_back({std::string(bytes, q, z - q), int32_t(le32(d + z + 1)),
                        int32_t(le32(d + z + 9)), int32_t(le32(d + z + 13))});
        q = z + 1 + 16;
    }
    if (q + 1 != end) throwError("tile EXR has a malformed channel list");
    return list;
}

// Keeps in `w` what the attribute `name` of `type`, `size` bytes at `pos`, says.
void keepTileAttribute(TileExrHeaderWalk& w, const std::string& name, const std::string& type,
                       const std::string& bytes, size_t pos, uint32_t size) {
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    const int which = name == "dataWindow" ? 0 : name == "displayWindow" ? 1 : -1;
    if (which >= 0) {
        if (type != "box2i" || size != 16) throwError("tile EXR has a malformed {}", name);
        for (int k = 0; k < 4; ++k) w.win[which][k] = int32_t(le32(d + pos + 4 * k));
        w.standard |= 2u << which;
    } else if (name == "compression" && type == "compression") {
        w.compression = d[pos], w.standard |= 8u;
    } else if (name == "lineOrder" && type == "lineOrder") {
        w.lineOrder = d[pos], w.standard |= 16u;
    } else if (name == "pixelAspectRatio" && type == "float") {
        w.standard |= 32u;
    } else if (name == "screenWindowWidth" && type == "float") {
        w.standard |= 64u;
    } else if (name == "screenWindowCenter" && type == "v2f") {
        w.standard |= 128u;
    } else if (name == "tessera.tile" && type == "box2i") {
        for (int k = 0; k < 4; ++k) w.tile[k] = int32_t(le32(d + pos + 4 * k));
        w.haveTile = true;
    } else if (name == "tessera.samples" && type == "string") {
        w.samples.assign(bytes, pos, size);
        w.haveSamples = true;
    } else if (name == "tessera.invalid" && type == "string") {
        w.invalid.assign(bytes, pos, size);
        w.haveInvalid = true;
    } else if (name == "tessera.replicate" && type == "string") {
        w.replicate.assign(bytes, pos, size);
        w.haveReplicate = true;
    }
}

// The windows, once the header is read: both present, the data window inside the image.
void checkTileWindows(const TileExrHeaderWalk& w) {
    const bool haveData = w.standard & 2u, haveDisplay = w.standard & 4u;
    if (!haveData || !haveDisplay) throwError("tile EXR lacks its data or display window");
    // No image of the renderer is wider or taller than 65536 (the camera's limit), and
    // bounds here keep every later width/height computation far from int overflow.
    const int* dw = w.win[0];
    const int* sw = w.win[1];
    if (sw[0] != 0 || sw[1] != 0 || sw[2] < 0 || sw[3] < 0 || sw[2] >= 65536 || sw[3] >= 65536)
        throwError("tile EXR has a bad display window");
    if (dw[0] < 0 || dw[1] < 0 || dw[2] < dw[0] || dw[3] < dw[1] || dw[2] > sw[2] || dw[3] > sw[3])
        throwError("tile EXR data window lies outside the image");
}

TileExrHeaderWalk walkTileExrHeader(const std::string& bytes) {
    // OpenEXR allocates what a header declares before it checks it against the stream (a
    // file of a few hundred bytes can declare a string attribute of gigabytes): walk the
    // header here first, trusting nothing.
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    const size_t n = bytes.size();
    if (n < 8 || d[0] != 0x76 || d[1] != 0x2f || d[2] != 0x31 || d[3] != 0x01)
        throwError("a tile is not an EXR file");
    const uint32_t version = le32(d + 4);
    // Workers write single-part scanline images; multi-part and deep files take other paths.
    if ((version & 0xff) != 2 || (version & 0x1800) != 0)
        throwError("tile EXR is not a single-part flat image (version field {:#x})", version);
    TileExrHeaderWalk w;
    w.version = version;
    size_t pos = 8;
    auto cstr = [&](const char* what) {
        size_t end = pos;
        while (end < n && d[end] != 0 && end - pos < 256) ++end;
        if (end >= n || d[end] != 0) throwError("tile EXR header is cut or has a bad {}", what);
        std::string out(bytes, pos, end - pos);
        pos = end + 1;
        return out;
    };
    while (true) {
        std::string name = cstr("attribute name");
        if (name.empty()) break;
        std::string type = cstr("attribute type");
        if (n - pos < 4) throwError("tile EXR header is cut");
        const uint32_t size = le32(d + pos);
        pos += 4;
        if (size > n - pos)
            throwError("tile EXR attribute \"{}\" declares {} bytes, more than the file holds",
                       printable(name), size);
        bool known = tileAttributeType(name, type, size);
        if (type == "chlist") {
            std::vector<TileExrHeaderWalk::Channel> list = readChannelList(bytes, pos, size);
            if (name == "channels") w.channels = std::move(list), w.standard |= 1u;
            known = true;
        }
        if (!known)
            throwError("tile EXR attribute \"{}\" has type \"{}\", which tiles never carry",
                       printable(name), printable(type));
        keepTileAttribute(w, name, type, bytes, pos, size);
        pos += size;
    }
    checkTileWindows(w);
    w.end = pos;
    return w;
}

}  // namespace

Rect peekTileExrDataWindow(const std::string& bytes) {
    const TileExrHeaderWalk w = walkTileExrHeader(bytes);
    return Rect{w.win[0][0], w.win[0][1], w.win[0][2] + 1, w.win[0][3] + 1};
}

TileCompression tileCompressionFor(double renderSeconds, size_t pixels) {
    // ZIP costs a tile's encoding far more than storing it plain: only a unit that rendered
    // long enough for that cost to vanish beside it is compressed (docs/performance.md).
    // A model of ZIP's cost: 20 bytes a pixel at a rate of one core of an ordinary machine.
    constexpr double kZipSecondsPerPixel = 20.0 / 40e6;
    return renderSeconds >= 100.0 * kZipSecondsPerPixel * double(pixels) ? TileCompression::Zip
                                                                         : TileCompression::None;
}

namespace {

std::string samplesAttribute(const WeightedTile& t) {
    return std::to_string(t.sampleBegin) + " " + std::to_string(t.sampleEnd);
}

// The tessera.* attributes (null: absent), as both readers check and store them.
void readTesseraAttributes(WeightedTile& t, const Rect* tile, const std::string* samples,
                           const std::string* invalid, const std::string* replicate) {
    if (!tile || !samples || !invalid) throwError("tile EXR lacks the tessera.* attributes");
    t.tile = *tile;
    if (t.tile.empty() || !t.region.contains(t.tile))
        throwError("tile rectangle does not lie inside the tile's data window");
    unsigned long long b = 0, e = 0, inv = 0;
    if (std::sscanf(samples->c_str(), "%llu %llu", &b, &e) != 2 || e < b)
        throwError("bad tessera.samples attribute");
    if (std::sscanf(invalid->c_str(), "%llu", &inv) != 1)
        throwError("bad tessera.invalid attribute");
    t.sampleBegin = b;
    t.sampleEnd = e;
    t.invalidSamples = inv;
    if (replicate) {
        unsigned long long r = 0;
        char extra = 0;
        if (std::sscanf(replicate->c_str(), "%llu%c", &r, &extra) != 1 || (r & (r - 1)) != 0)
            throwError("bad tessera.replicate attribute (a power of two or 0)");
        t.replicate = r;
    }
}

// An uncompressed tile is written and read here rather than by OpenEXR: for a small unit's
// tile, OpenEXR's header objects and its value-by-value copy cost more than the bytes, on the
// worker and on the coordinator. The bytes are the ones OpenEXR writes for the same tile (the
// tests compare them), so that any EXR reader still reads them.
constexpr int32_t kExrUint = 0, kExrFloat = 2;
// Channels in the file's order (OpenEXR sorts them by name), and where each pixel's value of
// it goes: 0-3 the R, G, B, W of rgbw, 4 the count.
constexpr std::pair<char, int> kPlainChannels[] = {
    {'B', 2}, {'G', 1}, {'N', 4}, {'R', 0}, {'W', 3}};

void putLe32(std::string& s, uint32_t v) {
    const char b[4] = {char(v), char(v >> 8), char(v >> 16), char(v >> 24)};
    s.append(b, 4);
}
void putLe64(std::string& s, uint64_t v) {
    putLe32(s, uint32_t(v));
    putLe32(s, uint32_t(v >> 32));
}
void putAttributeStart(std::string& s, const char* name, const char* type, uint32_t size) {
    s.append(name).push_back('\0');
    s.append(type).push_back('\0');
    putLe32(s, size);
}
void putBox(std::string& s, const char* name, const Rect& r) {
    putAttributeStart(s, name, "box2i", 16);
    for (int v : {r.x0, r.y0, r.x1 - 1, r.y1 - 1}) putLe32(s, uint32_t(v));
}
void putString(std::string& s, const char* name, const std::string& v) {
    putAttributeStart(s, name, "string", uint32_t(v.size()));
    s += v;
}
void putFloat(std::string& s, float v) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    putLe32(s, u);
}

std::string encodePlainTile(const WeightedTile& t) {
    const int w = t.region.width(), h = t.region.height();
    const size_t lineBytes = size_t(w) * 5 * 4;
    std::string s;
    s.reserve(512 + size_t(h) * (16 + lineBytes));
    s.append("\x76\x2f\x31\x01\x02\x00\x00\x00", 8);  // magic, version 2, scanline
    // The attributes in OpenEXR's order: by name.
    putAttributeStart(s, "channels", "chlist", 5 * 18 + 1);
    for (const auto& [name, slot] : kPlainChannels) {
        s.push_back(name);
        s.push_back('\0');
        putLe32(s, uint32_t(slot == 4 ? kExrUint : kExrFloat));
        putLe32(s, 0);  // pLinear and reserved
        putLe32(s, 1);  // x sampling
        putLe32(s, 1);  // y sampling
    }
    s.push_back('\0');
    putAttributeStart(s, "compression", "compression", 1);
    s.push_back('\0');  // NO_COMPRESSION
    putBox(s, "dataWindow", t.region);
    putBox(s, "displayWindow", Rect{0, 0, t.imageWidth, t.imageHeight});
    putAttributeStart(s, "lineOrder", "lineOrder", 1);
    s.push_back('\0');  // INCREASING_Y
    putAttributeStart(s, "pixelAspectRatio", "float", 4);
    putFloat(s, 1.0f);
    putAttributeStart(s, "screenWindowCenter", "v2f", 8);
    putFloat(s, 0.0f);
    putFloat(s, 0.0f);
    putAttributeStart(s, "screenWindowWidth", "float", 4);
    putFloat(s, 1.0f);
    putString(s, "tessera.invalid", std::to_string(t.invalidSamples));
    if (t.replicate != 1) putString(s, "tessera.replicate", std::to_string(t.replicate));
    putString(s, "tessera.samples", samplesAttribute(t));
    putBox(s, "tessera.tile", t.tile);
    s.push_back('\0');
    // The line offset table, then one chunk per line: y, byte count, each channel's values.
    const uint64_t first = s.size() + 8 * size_t(h);
    for (int y = 0; y < h; ++y) putLe64(s, first + uint64_t(y) * (8 + lineBytes));
    const size_t pixelsAt = s.size();
    s.resize(pixelsAt + size_t(h) * (8 + lineBytes));
    char* p = s.data() + pixelsAt;
    for (int y = 0; y < h; ++y) {
        const uint32_t head[2] = {uint32_t(t.region.y0 + y), uint32_t(lineBytes)};
        std::memcpy(p, head, 8);  // little-endian, as readPlainTile requires of the machine
        p += 8;
        const size_t row = size_t(y) * size_t(w);
        for (const auto& [name, slot] : kPlainChannels) {
            if (slot == 4) {
                std::memcpy(p, &t.count[row], size_t(w) * 4);
                p += size_t(w) * 4;
                continue;
            }
            for (int x = 0; x < w; ++x, p += 4)
                std::memcpy(p, &t.rgbw[(row + size_t(x)) * 4 + size_t(slot)], 4);
        }
    }
    return s;
}

// Whether the header is one OpenEXR writes for a tile: its channels, their types and
// sampling, increasing lines, the standard attributes (the tessera.* ones are checked when
// they are read).
bool tileLayout(const TileExrHeaderWalk& hw) {
    if constexpr (std::endian::native != std::endian::little) return false;
    if (hw.version != 2 || hw.standard != 0xffu || hw.lineOrder != 0 ||
        hw.channels.size() != std::size(kPlainChannels))
        return false;
    for (size_t c = 0; c < hw.channels.size(); ++c) {
        const TileExrHeaderWalk::Channel& ch = hw.channels[c];
        const auto& [name, slot] = kPlainChannels[c];
        if (ch.name != std::string(1, name) || ch.type != (slot == 4 ? kExrUint : kExrFloat) ||
            ch.xSampling != 1 || ch.ySampling != 1)
            return false;
    }
    return true;
}

// The chunks of a scanline EXR of `h` lines starting at `y0`, `linesPerChunk` lines each:
// where each chunk's data starts and how many bytes it has; false if the offset table or a
// chunk's own y and size do not fit the file.
bool tileChunks(const std::string& bytes, const TileExrHeaderWalk& hw, int y0, int h,
                int linesPerChunk, std::vector<std::pair<const unsigned char*, uint32_t>>* out) {
    const size_t n = bytes.size(),
                 chunks = (size_t(h) + size_t(linesPerChunk) - 1) / size_t(linesPerChunk);
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    if ((n - hw.end) / 8 < chunks) return false;
    out->resize(chunks);
    for (size_t k = 0; k < chunks; ++k) {
        const uint64_t o =
            uint64_t(le32(d + hw.end + 8 * k)) | uint64_t(le32(d + hw.end + 8 * k + 4)) << 32;
        if (o > n || n - o < 8 ||
            int64_t(int32_t(le32(d + o))) != int64_t(y0) + int64_t(k) * linesPerChunk)
            return false;
        const uint32_t size = le32(d + o + 4);
        if (n - o - 8 < size) return false;
        (*out)[k] = {d + o + 8, size};
    }
    return true;
}

// The windows and tessera.* attributes into `t`, and room for its pixels.
void startTile(const TileExrHeaderWalk& hw, WeightedTile& t) {
    const int* dw = hw.win[0];
    const int* sw = hw.win[1];
    t.imageWidth = sw[2] + 1;
    t.imageHeight = sw[3] + 1;
    t.region = Rect{dw[0], dw[1], dw[2] + 1, dw[3] + 1};
    // Bounded like the windows (a box beyond them lies outside the region anyway), so that
    // the inclusive maxima convert without overflow.
    const Rect tile = Rect{hw.tile[0], hw.tile[1], std::min(hw.tile[2], 65536) + 1,
                           std::min(hw.tile[3], 65536) + 1};
    readTesseraAttributes(t, hw.haveTile ? &tile : nullptr, hw.haveSamples ? &hw.samples : nullptr,
                          hw.haveInvalid ? &hw.invalid : nullptr,
                          hw.haveReplicate ? &hw.replicate : nullptr);
    t.rgbw.resize(t.pixelCount() * 4);
    t.count.resize(t.pixelCount());
}

// Line y of the tile from `p`: each channel's w values in the file's order.
void readLine(const unsigned char* p, int y, WeightedTile& t) {
    const int w = t.region.width();
    const size_t row = size_t(y) * size_t(w);
    for (size_t c = 0; c < std::size(kPlainChannels); ++c, p += size_t(w) * 4) {
        const int slot = kPlainChannels[c].second;
        if (slot == 4)
            std::memcpy(&t.count[row], p, size_t(w) * 4);
        else
            for (int x = 0; x < w; ++x)
                std::memcpy(&t.rgbw[(row + size_t(x)) * 4 + size_t(slot)], p + 4 * size_t(x), 4);
    }
}

// Reads a tile of exactly the shape encodePlainTile writes; false (nothing read) for anything
// else, which OpenEXR then reads or rejects as before.
bool readPlainTile(const std::string& bytes, const TileExrHeaderWalk& hw, WeightedTile& t) {
    if (hw.compression != 0 || !tileLayout(hw)) return false;
    const int* dw = hw.win[0];
    const int w = dw[2] - dw[0] + 1, h = dw[3] - dw[1] + 1;
    const size_t lineBytes = size_t(w) * 5 * 4;
    std::vector<std::pair<const unsigned char*, uint32_t>> lines;
    if (!tileChunks(bytes, hw, dw[1], h, 1, &lines)) return false;
    for (const auto& [p, size] : lines)
        if (size != lineBytes) return false;
    startTile(hw, t);
    for (int y = 0; y < h; ++y) readLine(lines[size_t(y)].first, y, t);
    return true;
}

// This thread's decompressor (libdeflate's decompressors keep no state between calls, but
// each costs an allocation to make).
libdeflate_decompressor* inflater() {
    struct Free {
        void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
    };
    thread_local const std::unique_ptr<libdeflate_decompressor, Free> d(
        libdeflate_alloc_decompressor());
    if (!d) throw std::bad_alloc();
    return d.get();
}

// Reads a ZIP-compressed tile (ZIPS: a line per chunk, ZIP: 16) of the layout OpenEXR writes
// for a tile, as OpenEXR 3.1 does: each chunk is zlib data (or its raw bytes, where zlib would
// not have made it smaller), whose bytes were split into even and odd halves and delta coded.
// False (nothing read) for anything else, damaged data included, which OpenEXR then reads or
// rejects as before: the coordinator decodes every result, and OpenEXR's per-file setup costs
// as much as the inflating.
bool readZipTile(const std::string& bytes, const TileExrHeaderWalk& hw, WeightedTile& t) {
    if ((hw.compression != 2 && hw.compression != 3) || !tileLayout(hw)) return false;
    const int linesPerChunk = hw.compression == 2 ? 1 : 16;
    const int* dw = hw.win[0];
    const int w = dw[2] - dw[0] + 1, h = dw[3] - dw[1] + 1;
    const size_t lineBytes = size_t(w) * 5 * 4;
    std::vector<std::pair<const unsigned char*, uint32_t>> chunks;
    if (!tileChunks(bytes, hw, dw[1], h, linesPerChunk, &chunks)) return false;
    // The chunks' lines, back to back: line y of the tile at y * lineBytes.
    std::vector<unsigned char> packed(lineBytes * size_t(linesPerChunk)),
        pixels(lineBytes * size_t(h));
    for (size_t k = 0; k < chunks.size(); ++k) {
        const int first = int(k) * linesPerChunk, count = std::min(linesPerChunk, h - first);
        const size_t rawSize = lineBytes * size_t(count);
        const auto [p, size] = chunks[k];
        unsigned char* out = pixels.data() + size_t(first) * lineBytes;
        if (size > rawSize) return false;
        if (size == rawSize) {
            std::memcpy(out, p, rawSize);
            continue;
        }
        if (libdeflate_zlib_decompress(inflater(), p, size, packed.data(), rawSize, nullptr) !=
            LIBDEFLATE_SUCCESS)
            return false;
        for (size_t i = 1; i < rawSize; ++i) packed[i] = uint8_t(packed[i - 1] + packed[i] - 128);
        const unsigned char* even = packed.data();
        const unsigned char* odd = packed.data() + (rawSize + 1) / 2;
        for (size_t i = 0; i < rawSize / 2; ++i) {
            out[2 * i] = even[i];
            out[2 * i + 1] = odd[i];
        }
        if (rawSize % 2) out[rawSize - 1] = even[rawSize / 2];
    }
    startTile(hw, t);
    for (int y = 0; y < h; ++y) readLine(pixels.data() + size_t(y) * lineBytes, y, t);
    return true;
}

}  // namespace

std::string encodeTileExr(const WeightedTile& t, TileCompression c) {
    if (t.region.empty()) throwError("cannot encode an empty tile");
    if (c == TileCompression::None && std::endian::native == std::endian::little)
        return encodePlainTile(t);
    return tile_exr_detail::encodeWithOpenExr(t, c);
}

namespace {

// OpenEXR's reading of a tile whose header was walked (walkTileExrHeader).
WeightedTile decodeWalkedWithOpenExr(const std::string& bytes);

WeightedTile decodeWalked(const std::string& bytes, const TileExrHeaderWalk& w) {
    WeightedTile t;
    if (readPlainTile(bytes, w, t) || readZipTile(bytes, w, t)) return t;
    return decodeWalkedWithOpenExr(bytes);
}

}  // namespace

std::optional<WeightedTile> tile_exr_detail::decodePlain(const std::string& bytes) {
    WeightedTile t;
    if (!readPlainTile(bytes, walkTileExrHeader(bytes), t)) return std::nullopt;
    return t;
}

std::optional<WeightedTile> tile_exr_detail::decodeZip(const std::string& bytes) {
    WeightedTile t;
    if (!readZipTile(bytes, walkTileExrHeader(bytes), t)) return std::nullopt;
    return t;
}

WeightedTile decodeTileExr(const std::string& bytes) {
    return decodeWalked(bytes, walkTileExrHeader(bytes));
}

WeightedTile decodeTileExr(const std::string& bytes,
                           const std::function<std::string(const Rect&)>& checkWindow) {
    const TileExrHeaderWalk w = walkTileExrHeader(bytes);
    const Rect window{w.win[0][0], w.win[0][1], w.win[0][2] + 1, w.win[0][3] + 1};
    if (std::string bad = checkWindow(window); !bad.empty()) throw Error(bad);
    return decodeWalked(bytes, w);
}

std::string tile_exr_detail::encodeWithOpenExr(const WeightedTile& t, TileCompression c) {
    if (t.region.empty()) throwError("cannot encode an empty tile");
    Imf::Header h(box(Rect{0, 0, t.imageWidth, t.imageHeight}), box(t.region));
    h.compression() = c == TileCompression::Zip ? Imf::ZIP_COMPRESSION : Imf::NO_COMPRESSION;
    for (const char* c : {"R", "G", "B", "W"}) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
    h.channels().insert("N", Imf::Channel(Imf::UINT));
    h.insert("tessera.tile", Imf::Box2iAttribute(box(t.tile)));
    h.insert("tessera.samples", Imf::StringAttribute(samplesAttribute(t)));
    h.insert("tessera.invalid", Imf::StringAttribute(std::to_string(t.invalidSamples)));
    // Absent means 1 (every sample independent): tiles of older workers decode as before.
    if (t.replicate != 1)
        h.insert("tessera.replicate", Imf::StringAttribute(std::to_string(t.replicate)));

    const int w = t.region.width();
    const size_t xs = 4 * sizeof(float), ys = xs * size_t(w);
    // OpenEXR addresses pixels by absolute (x, y): shift the base by the data window origin.
    const ptrdiff_t origin = ptrdiff_t(t.region.y0) * w + t.region.x0;
    Imf::FrameBuffer fb;
    const char* base = reinterpret_cast<const char*>(t.rgbw.data()) - origin * ptrdiff_t(xs);
    for (int c = 0; c < 4; ++c)
        fb.insert(std::string(1, "RGBW"[c]),
                  Imf::Slice(Imf::FLOAT, const_cast<char*>(base + c * sizeof(float)), xs, ys));
    const char* nbase =
        reinterpret_cast<const char*>(t.count.data()) - origin * ptrdiff_t(sizeof(uint32_t));
    fb.insert("N", Imf::Slice(Imf::UINT, const_cast<char*>(nbase), sizeof(uint32_t),
                              sizeof(uint32_t) * size_t(w)));
    MemOStream os;
    {
        Imf::OutputFile out(os, h, 1);
        out.setFrameBuffer(fb);
        out.writePixels(t.region.height());
    }
    return std::move(os.data_);
}

WeightedTile tile_exr_detail::decodeWithOpenExr(const std::string& bytes) {
    walkTileExrHeader(bytes);
    return decodeWalkedWithOpenExr(bytes);
}

namespace {

WeightedTile decodeWalkedWithOpenExr(const std::string& bytes) {
    try {
        MemIStream is(bytes);
        Imf::InputFile in(is, 1);
        const Imf::Header& h = in.header();
        WeightedTile t;
        Rect disp = rect(h.displayWindow());
        if (disp.x0 != 0 || disp.y0 != 0 || disp.empty())
            throwError("tile EXR has a bad display window");
        t.imageWidth = disp.x1;
        t.imageHeight = disp.y1;
        t.region = rect(h.dataWindow());
        if (t.region.empty() || !disp.contains(t.region))
            throwError("tile EXR data window lies outside the image");
        for (const char* c : {"R", "G", "B", "W"}) {
            const Imf::Channel* ch = h.channels().findChannel(c);
            if (!ch || ch->type != Imf::FLOAT || ch->xSampling != 1 || ch->ySampling != 1)
                throwError("tile EXR lacks float channel {}", c);
        }
        const Imf::Channel* nch = h.channels().findChannel("N");
        if (!nch || nch->type != Imf::UINT) throwError("tile EXR lacks uint channel N");
        auto* ta = h.findTypedAttribute<Imf::Box2iAttribute>("tessera.tile");
        auto* sa = h.findTypedAttribute<Imf::StringAttribute>("tessera.samples");
        auto* ia = h.findTypedAttribute<Imf::StringAttribute>("tessera.invalid");
        auto* ra = h.findTypedAttribute<Imf::StringAttribute>("tessera.replicate");
        const Rect tile = ta ? rect(ta->value()) : Rect{};
        readTesseraAttributes(t, ta ? &tile : nullptr, sa ? &sa->value() : nullptr,
                              ia ? &ia->value() : nullptr, ra ? &ra->value() : nullptr);
        t.rgbw.assign(t.pixelCount() * 4, 0.0f);
        t.count.assign(t.pixelCount(), 0u);

        const int w = t.region.width();
        const size_t xs = 4 * sizeof(float), ys = xs * size_t(w);
        const ptrdiff_t origin = ptrdiff_t(t.region.y0) * w + t.region.x0;
        Imf::FrameBuffer fb;
        char* base = reinterpret_cast<char*>(t.rgbw.data()) - origin * ptrdiff_t(xs);
        for (int c = 0; c < 4; ++c)
            fb.insert(std::string(1, "RGBW"[c]),
                      Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, ys));
        char* nbase =
            reinterpret_cast<char*>(t.count.data()) - origin * ptrdiff_t(sizeof(uint32_t));
        fb.insert("N",
                  Imf::Slice(Imf::UINT, nbase, sizeof(uint32_t), sizeof(uint32_t) * size_t(w)));
        in.setFrameBuffer(fb);
        in.readPixels(t.region.y0, t.region.y1 - 1);
        return t;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throwError("malformed tile EXR: {}", e.what());
    }
}

}  // namespace

}  // namespace tessera
