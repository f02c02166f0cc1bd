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
        if (n < 0 || pos_ + size_t(n) > d_.size())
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

}  // namespace

std::string encodeTileExr(const WeightedTile& t) {
    if (t.region.empty()) throwError("cannot encode an empty tile");
    Imf::Header h(box(Rect{0, 0, t.imageWidth, t.imageHeight}), box(t.region));
    h.compression() = Imf::ZIP_COMPRESSION;
    for (const char* c : {"R", "G", "B", "W"}) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
    h.channels().insert("N", Imf::Channel(Imf::UINT));
    h.insert("tessera.tile", Imf::Box2iAttribute(box(t.tile)));
    h.insert("tessera.samples",
             Imf::StringAttribute(std::to_string(t.sampleBegin) + " " + std::to_string(t.sampleEnd)));
    h.insert("tessera.invalid", Imf::StringAttribute(std::to_string(t.invalidSamples)));

    const int w = t.region.width();
    const size_t xs = 4 * sizeof(float), ys = xs * size_t(w);
    // OpenEXR addresses pixels by absolute (x, y): shift the base by the data window origin.
    const ptrdiff_t origin = ptrdiff_t(t.region.y0) * w + t.region.x0;
    Imf::FrameBuffer fb;
    const char* base = reinterpret_cast<const char*>(t.rgbw.data()) - origin * ptrdiff_t(xs);
    for (int c = 0; c < 4; ++c)
        fb.insert(std::string(1, "RGBW"[c]),
                  Imf::Slice(Imf::FLOAT, const_cast<char*>(base + c * sizeof(float)), xs, ys));
    const char* nbase = reinterpret_cast<const char*>(t.count.data()) -
                        origin * ptrdiff_t(sizeof(uint32_t));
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
        t.rgbw.assign(t.pixelCount() * 4, 0.0f);
        t.count.assign(t.pixelCount(), 0u);

        const int w = t.region.width();
        const size_t xs = 4 * sizeof(float), ys = xs * size_t(w);
        const ptrdiff_t origin = ptrdiff_t(t.region.y0) * w + t.region.x0;
        Imf::FrameBuffer fb;
        char* base = reinterpret_cast<char*>(t.rgbw.data()) - origin * ptrdiff_t(xs);
        for (int c = 0; c < 4; ++c)
            fb.insert(std::string(1, "RGBW"[c]), Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, ys));
        char* nbase = reinterpret_cast<char*>(t.count.data()) - origin * ptrdiff_t(sizeof(uint32_t));
        fb.insert("N", Imf::Slice(Imf::UINT, nbase, sizeof(uint32_t), sizeof(uint32_t) * size_t(w)));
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
