#include "tessera/image.h"

#include <ImfChannelList.h>
#include <ImfDoubleAttribute.h>
#include <ImfFloatAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfMatrixAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <fmt/format.h>
#include <png.h>

#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>

#include "tessera/error.h"

namespace tessera {

namespace {

void insertAttribute(Imf::Header& h, const std::string& name, const ExrValue& v) {
    std::visit(
        [&](const auto& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, std::string>) {
                h.insert(name, Imf::StringAttribute(x));
            } else if constexpr (std::is_same_v<T, int>) {
                h.insert(name, Imf::IntAttribute(x));
            } else if constexpr (std::is_same_v<T, float>) {
                h.insert(name, Imf::FloatAttribute(x));
            } else if constexpr (std::is_same_v<T, double>) {
                h.insert(name, Imf::DoubleAttribute(x));
            } else {
                float m[4][4];
                for (int i = 0; i < 16; ++i) m[i / 4][i % 4] = x[size_t(i)];
                h.insert(name, Imf::M44fAttribute(Imath::M44f(m)));
            }
        },
        v);
}

std::string utcNow() {
    std::time_t t = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y:%m:%d %H:%M:%S", &tm);
    return buf;
}

// The shortest text that reads back as the same number; integers without a fraction.
std::string numberText(double v) {
    if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 9007199254740992.0)
        return fmt::format("{:.0f}", v);
    return fmt::format("{}", v);
}

}  // namespace

void writeExr(const std::string& path, const Image& img, const ExrAttributes& attrs) {
    try {
        Imf::Header h(img.width, img.height);
        h.compression() = Imf::ZIP_COMPRESSION;
        for (const char* c : {"R", "G", "B"}) h.channels().insert(c, Imf::Channel(Imf::FLOAT));
        if (!attrs.count("Software"))
            h.insert("Software", Imf::StringAttribute(std::string("tessera ") + TESSERA_VERSION));
        if (!attrs.count("DateTime")) h.insert("DateTime", Imf::StringAttribute(utcNow()));
        for (auto& [k, v] : attrs) insertAttribute(h, k, v);
        Imf::FrameBuffer fb;
        const size_t xs = 3 * sizeof(float), ys = xs * size_t(img.width);
        char* base = reinterpret_cast<char*>(const_cast<float*>(img.rgb.data()));
        for (int c = 0; c < 3; ++c)
            fb.insert(std::string(1, "RGB"[c]),
                      Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, ys));
        // Write to a temporary name and rename: a crash never leaves a half-written image.
        std::string tmp = path + ".tmp";
        {
            Imf::OutputFile out(tmp.c_str(), h);
            out.setFrameBuffer(fb);
            out.writePixels(img.height);
        }
        std::filesystem::rename(tmp, path);
    } catch (const std::exception& e) {
        throwError("cannot write {}: {}", path, e.what());
    }
}

Image readExr(const std::string& path, Metadata* meta) {
    try {
        Imf::InputFile in(path.c_str());
        const Imf::Header& h = in.header();
        Imath::Box2i dw = h.dataWindow();
        int w = dw.max.x - dw.min.x + 1, hh = dw.max.y - dw.min.y + 1;
        Image img(w, hh);
        Imf::FrameBuffer fb;
        const size_t xs = 3 * sizeof(float), ys = xs * size_t(w);
        char* base = reinterpret_cast<char*>(img.rgb.data()) -
                     (ptrdiff_t(dw.min.y) * w + dw.min.x) * ptrdiff_t(xs);
        for (int c = 0; c < 3; ++c)
            fb.insert(std::string(1, "RGB"[c]),
                      Imf::Slice(Imf::FLOAT, base + c * sizeof(float), xs, ys, 1, 1, 0.0));
        in.setFrameBuffer(fb);
        in.readPixels(dw.min.y, dw.max.y);
        if (meta)
            for (auto it = h.begin(); it != h.end(); ++it) {
                const Imf::Attribute& a = it.attribute();
                if (auto* s = dynamic_cast<const Imf::StringAttribute*>(&a)) {
                    (*meta)[it.name()] = s->value();
                } else if (auto* i = dynamic_cast<const Imf::IntAttribute*>(&a)) {
                    (*meta)[it.name()] = std::to_string(i->value());
                } else if (auto* f = dynamic_cast<const Imf::FloatAttribute*>(&a)) {
                    (*meta)[it.name()] = fmt::format("{}", f->value());
                } else if (auto* d = dynamic_cast<const Imf::DoubleAttribute*>(&a)) {
                    (*meta)[it.name()] = numberText(d->value());
                } else if (auto* m = dynamic_cast<const Imf::M44fAttribute*>(&a)) {
                    std::string t;
                    for (int r = 0; r < 4; ++r)
                        for (int c = 0; c < 4; ++c)
                            t += fmt::format("{}{}", t.empty() ? "" : " ", m->value()[r][c]);
                    (*meta)[it.name()] = t;
                }
            }
        return img;
    } catch (const std::exception& e) {
        throwError("cannot read {}: {}", path, e.what());
    }
}

namespace {
std::vector<unsigned char> toSrgb8(const Image& img, float exposure) {
    std::vector<unsigned char> px(img.rgb.size());
    float scale = std::exp2(exposure);
    for (size_t i = 0; i < img.rgb.size(); ++i) {
        float v = img.rgb[i] * scale;
        if (!(v > 0)) v = 0;  // also maps NaN to black
        v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
        px[i] = (unsigned char)std::lround(std::min(v, 1.0f) * 255.0f);
    }
    return px;
}
}  // namespace

std::string encodePng(const Image& img, float exposure) {
    auto px = toSrgb8(img, exposure);
    std::string out;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) {
        png_destroy_write_struct(&png, &info);
        throwError("cannot encode PNG: out of memory");
    }
    // libpng reports errors by longjmp; nothing with a destructor may live between here and
    // the calls below, which is why `rows` is filled before setjmp.
    std::vector<png_bytep> rows(size_t(img.height));
    for (int y = 0; y < img.height; ++y) rows[size_t(y)] = &px[size_t(y) * img.width * 3];
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        throwError("cannot encode PNG of {}x{}", img.width, img.height);
    }
    png_set_write_fn(
        png, &out,
        [](png_structp p, png_bytep data, png_size_t n) {
            static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(data), n);
        },
        [](png_structp) {});
    png_set_IHDR(png, info, png_uint_32(img.width), png_uint_32(img.height), 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    png_write_image(png, rows.data());
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return out;
}

void writePng(const std::string& path, const Image& img, float exposure) {
    std::string bytes = encodePng(img, exposure);
    std::string tmp = path + ".tmp";
    {
        std::ofstream f(tmp, std::ios::binary);
        f.write(bytes.data(), std::streamsize(bytes.size()));
        if (!f) throwError("cannot write {}", path);
    }
    std::filesystem::rename(tmp, path);
}

ImageDiff compareImages(const Image& a, const Image& ref) {
    if (a.width != ref.width || a.height != ref.height)
        throwError("images differ in size: {}x{} vs {}x{}", a.width, a.height, ref.width,
                   ref.height);
    ImageDiff d;
    d.pixels = size_t(a.width) * a.height;
    double se = 0, rel = 0;
    for (size_t i = 0; i < d.pixels; ++i) {
        bool differs = false;
        for (int c = 0; c < 3; ++c) {
            double x = a.rgb[i * 3 + c], r = ref.rgb[i * 3 + c];
            double e = x - r;
            se += e * e;
            rel += e * e / (r * r + 0.01);
            d.maxAbs = std::max(d.maxAbs, std::abs(e));
            differs |= x != r;
        }
        d.differingPixels += differs;
    }
    double n = double(d.pixels) * 3;
    d.mse = n > 0 ? se / n : 0;
    d.rmse = std::sqrt(d.mse);
    d.relmse = n > 0 ? rel / n : 0;
    return d;
}

}  // namespace tessera
