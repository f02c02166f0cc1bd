// A linear float RGB image and its file formats.
#pragma once

#include <array>
#include <map>
#include <string>
#include <variant>
#include <vector>

namespace tessera {

struct Image {
    int width = 0, height = 0;
    std::vector<float> rgb;  // row-major, 3 floats per pixel
    Image() = default;
    Image(int w, int h) : width(w), height(h), rgb(size_t(w) * h * 3, 0.0f) {}
    float* at(int x, int y) { return &rgb[(size_t(y) * width + x) * 3]; }
    const float* at(int x, int y) const { return &rgb[(size_t(y) * width + x) * 3]; }
};

// An EXR header attribute, typed as OpenEXR types it (and as pbrt-v4 writes its own): a
// string, an int, a float, a double, or a 4x4 matrix (row-major, for column vectors).
using Matrix44f = std::array<float, 16>;
using ExrValue = std::variant<std::string, int, float, double, Matrix44f>;
using ExrAttributes = std::map<std::string, ExrValue>;
// Header attributes as text, as readExr gives them.
using Metadata = std::map<std::string, std::string>;

// Float RGB EXR (OpenEXR) with these attributes, plus "Software" ("tessera VERSION") and
// "DateTime" (UTC now, "YYYY:MM:DD HH:MM:SS" as in TIFF and EXIF) unless given.
void writeExr(const std::string& path, const Image& img, const ExrAttributes& attrs = {});
// Reads R, G, B of any EXR (OpenEXR); if `meta` is given, every attribute of a type ExrValue
// has as text (numbers in their shortest exact form, a matrix as 16 numbers).
Image readExr(const std::string& path, Metadata* meta = nullptr);
// 8-bit sRGB PNG preview (libpng: small enough for the worker and coordinator images), exposure in
// stops applied before encoding.
void writePng(const std::string& path, const Image& img, float exposure = 0.0f);
// Encodes the same preview into memory.
std::string encodePng(const Image& img, float exposure = 0.0f);

// The error metrics Tessera reports; `ref` is the reference.
struct ImageDiff {
    double mse = 0, rmse = 0, relmse = 0, maxAbs = 0;
    size_t differingPixels = 0;
    size_t pixels = 0;
};
// relMSE = mean over pixels and channels of (a - r)^2 / (r^2 + 0.01).
ImageDiff compareImages(const Image& a, const Image& ref);

}  // namespace tessera
