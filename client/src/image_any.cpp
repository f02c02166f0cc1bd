#include "image_any.h"

#include <dlfcn.h>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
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

}  // namespace

Image readAnyImage(const std::string& path) {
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
    return img;
}

}  // namespace tessera::cli
