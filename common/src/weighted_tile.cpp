#include "tessera/weighted_tile.h"

#include <ImfBoxAttribute.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>

#include <cstring>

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
        // 2^64-1 made pos_ + n wrap and read before the buffer; found by fuzz_tile_exr).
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

}  // namespace

Rect peekTileExrDataWindow(const std::string& bytes) {
    // OpenEXR allocates what a header declares before it checks it against the stream (a
    // 500-byte file declaring a 2 GB string attribute made it allocate 2 GB, found by
    // fuzz_tile_exr): walk the header here first, trusting nothing.
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    const size_t n = bytes.size();
    if (n < 8 || d[0] != 0x76 || d[1] != 0x2f || d[2] != 0x31 || d[3] != 0x01)
        throwError("a tile is not an EXR file");
    const uint32_t version = le32(d + 4);
    // Workers write single-part scanline images; multi-part and deep files take other paths.
    if ((version & 0xff) != 2 || (version & 0x1800) != 0)
        throwError("tile EXR is not a single-part flat image (version field {:#x})", version);
    size_t pos = 8;
    auto cstr = [&](const char* what) {
        size_t end = pos;
        while (end < n && d[end] != 0 && end - pos < 256) ++end;
        if (end >= n || d[end] != 0) throwError("tile EXR header is cut or has a bad {}", what);
        std::string out(bytes, pos, end - pos);
        pos = end + 1;
        return out;
    };
    bool haveData = false, haveDisplay = false;
    int win[2][4] = {};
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
        // OpenEXR reads a typed value by its type, not by the declared size: only where the
        // two agree does this walk see what OpenEXR will. Hence only the types a worker's
        // tile carries, each checked to fill its size exactly.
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
        if (type == "chlist") {
            // Entries: name, NUL, 16 bytes; a NUL ends the list, on the last byte.
            size_t q = pos, end = pos + size;
            while (q < end && d[q] != 0) {
                size_t z = q;
                while (z < end && d[z] != 0) ++z;
                if (z >= end || z - q > 255 || end - (z + 1) < 16)
                    throwError("tile EXR has a malformed channel list");
                q = z + 1 + 16;
            }
            if (q + 1 != end) throwError("tile EXR has a malformed channel list");
            known = true;
        }
        if (!known)
            throwError("tile EXR attribute \"{}\" has type \"{}\", which tiles never carry",
                       printable(name), printable(type));
        const int which = name == "dataWindow" ? 0 : name == "displayWindow" ? 1 : -1;
        if (which >= 0) {
            if (type != "box2i" || size != 16) throwError("tile EXR has a malformed {}", name);
            for (int k = 0; k < 4; ++k) win[which][k] = int32_t(le32(d + pos + 4 * k));
            (which == 0 ? haveData : haveDisplay) = true;
        }
        pos += size;
    }
    if (!haveData || !haveDisplay) throwError("tile EXR lacks its data or display window");
    // No image of the renderer is wider or taller than 65536 (the camera's limit), and
    // bounds here keep every later width/height computation far from int overflow.
    const int* dw = win[0];
    const int* sw = win[1];
    if (sw[0] != 0 || sw[1] != 0 || sw[2] < 0 || sw[3] < 0 || sw[2] >= 65536 || sw[3] >= 65536)
        throwError("tile EXR has a bad display window");
    if (dw[0] < 0 || dw[1] < 0 || dw[2] < dw[0] || dw[3] < dw[1] || dw[2] > sw[2] || dw[3] > sw[3])
        throwError("tile EXR data window lies outside the image");
    return Rect{dw[0], dw[1], dw[2] + 1, dw[3] + 1};
}

TileCompression tileCompressionFor(double renderSeconds, size_t pixels) {
    // OpenEXR's ZIP writes a tile's 20 bytes a pixel at roughly 40 MB/s on one core (a 36² tile
    // of rendered values: about 0.7 ms); storing them plain costs a twentieth of that.
    constexpr double kZipSecondsPerPixel = 20.0 / 40e6;
    return renderSeconds >= 100.0 * kZipSecondsPerPixel * double(pixels) ? TileCompression::Zip
                                                                         : TileCompression::None;
}

std::string encodeTileExr(const WeightedTile& t, TileCompression c) {
    if (t.region.empty()) throwError("cannot encode an empty tile");
    Imf::Header h(box(Rect{0, 0, t.imageWidth, t.imageHeight}), box(t.region));
    h.compression() = c == TileCompression::Zip ? Imf::ZIP_COMPRESSION : Imf::NO_COMPRESSION;
    for (const char* c : {"R", "G", "B", "W"}) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
    h.channels().insert("N", Imf::Channel(Imf::UINT));
    h.insert("tessera.tile", Imf::Box2iAttribute(box(t.tile)));
    h.insert("tessera.samples", Imf::StringAttribute(std::to_string(t.sampleBegin) + " " +
                                                     std::to_string(t.sampleEnd)));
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

WeightedTile decodeTileExr(const std::string& bytes) {
    peekTileExrDataWindow(bytes);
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
        if (!ta || !sa || !ia) throwError("tile EXR lacks the tessera.* attributes");
        t.tile = rect(ta->value());
        if (t.tile.empty() || !t.region.contains(t.tile))
            throwError("tile rectangle does not lie inside the tile's data window");
        unsigned long long b = 0, e = 0, inv = 0;
        if (std::sscanf(sa->value().c_str(), "%llu %llu", &b, &e) != 2 || e < b)
            throwError("bad tessera.samples attribute");
        if (std::sscanf(ia->value().c_str(), "%llu", &inv) != 1)
            throwError("bad tessera.invalid attribute");
        t.sampleBegin = b;
        t.sampleEnd = e;
        t.invalidSamples = inv;
        if (auto* ra = h.findTypedAttribute<Imf::StringAttribute>("tessera.replicate")) {
            unsigned long long r = 0;
            char extra = 0;
            if (std::sscanf(ra->value().c_str(), "%llu%c", &r, &extra) != 1 || (r & (r - 1)) != 0)
                throwError("bad tessera.replicate attribute (a power of two or 0)");
            t.replicate = r;
        }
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

}  // namespace tessera
