#include "image_any.h"

#include <dlfcn.h>
#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>

#include "tessera/error.h"

namespace tessera::cli {

namespace {

namespace fs = std::filesystem;

using ReadFn = int (*)(const char*, int*, int*, float**, char*, size_t);
using FreeFn = void (*)(float*);

struct Module {
    ReadFn read = nullptr;
    FreeFn free = nullptr;
    std::string error;  // why it could not be loaded
};

// Beside the executable (build/bin, or an install's bin), then lib/ next to bin/.
const Module& module() {
    static const Module m = [] {
        Module r;
        std::error_code ec;
        fs::path exe = fs::read_symlink("/proc/self/exe", ec);
        std::vector<fs::path> candidates;
        if (!ec) {
            candidates.push_back(exe.parent_path() / kModuleFile);
            candidates.push_back(exe.parent_path().parent_path() / "lib" / kModuleFile);
        }
        std::string tried;
        for (const fs::path& p : candidates) {
            if (!fs::exists(p, ec)) {
                tried += (tried.empty() ? "" : ", ") + p.string();
                continue;
            }
            void* h = dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL);
            if (!h) {
                r.error = fmt::format("cannot load {}: {}", p.string(), dlerror());
                return r;
            }
            r.read = reinterpret_cast<ReadFn>(dlsym(h, "tessera_imageio_read"));
            r.free = reinterpret_cast<FreeFn>(dlsym(h, "tessera_imageio_free"));
            if (!r.read || !r.free) r.error = fmt::format("{} lacks its entry points", p.string());
            return r;
        }
        r.error = fmt::format("the OpenImageIO module {} is not installed (looked at {})",
                              kModuleFile, tried);
        return r;
    }();
    return m;
}

// The inverse of the sRGB transfer function (IEC 61966-2-1), as writePng encodes.
float srgbToLinear(float v) {
    if (!(v > 0)) return 0;
    return v <= 0.04045f ? v / 12.92f : float(std::pow((double(v) + 0.055) / 1.055, 2.4));
}

// What a display-referred file holds ("8-bit sRGB"), or "" for a format taken as linear. A
// PNG's bit depth is read from its header; the other such formats hold 8 bits.
std::string displayEncoding(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".png") {
        unsigned char h[25] = {};
        std::ifstream f(path, std::ios::binary);
        f.read(reinterpret_cast<char*>(h), sizeof h);
        const bool ihdr = f && std::equal(h + 12, h + 16, "IHDR");
        return ihdr && h[24] == 16 ? "16-bit sRGB" : "8-bit sRGB";
    }
    for (const char* e : {".jpg", ".jpeg", ".bmp", ".tga", ".gif"})
        if (ext == e) return "8-bit sRGB";
    return "";
}

}  // namespace

Image readAnyImage(const std::string& path, std::string* converted) {
    if (converted) converted->clear();
    std::string ext = fs::path(path).extension().string();
    if (ext == ".exr" || ext == ".EXR") return readExr(path);
    const Module& m = module();
    if (!m.read) throwError("cannot read {}: only EXR is built in, and {}", path, m.error);
    int w = 0, h = 0;
    float* rgb = nullptr;
    char err[512] = "";
    if (m.read(path.c_str(), &w, &h, &rgb, err, sizeof err) != 0)
        throwError("cannot read {}: {}", path, err);
    std::unique_ptr<float, FreeFn> owned(rgb, m.free);
    Image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float* s = rgb + (size_t(y) * size_t(w) + size_t(x)) * 3;
            float* o = img.at(x, y);
            o[0] = s[0];
            o[1] = s[1];
            o[2] = s[2];
        }
    // The module hands back the values as the file stores them, scaled to [0, 1].
    const std::string enc = displayEncoding(path);
    if (!enc.empty()) {
        for (float& v : img.rgb) v = srgbToLinear(v);
        if (converted) *converted = enc;
    }
    return img;
}

}  // namespace tessera::cli
