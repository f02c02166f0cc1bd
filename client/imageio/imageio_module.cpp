// The `tessera-imageio` module: reads any image OpenImageIO knows (HDR, PFM, TIFF, PNG, ...)
// for `tessera diff`. It is loaded by the client only when such a file is compared: linked
// into the client, OpenImageIO's large tree of shared libraries would be loaded at the start
// of every `tessera` call (status, watch, jobs).
//
// C interface (see client/src/image_any.cpp): the image's stored values as RGB floats,
// row-major. The caller converts display-referred formats (8- and 16-bit sRGB) to linear.
#include <OpenImageIO/imagebuf.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {
void setError(char* err, size_t cap, const std::string& msg) {
    if (!err || cap == 0) return;
    size_t n = std::min(cap - 1, msg.size());
    std::memcpy(err, msg.data(), n);
    err[n] = '\0';
}
}  // namespace

extern "C" {

__attribute__((visibility("default"))) int tessera_imageio_read(const char* path, int* width,
                                                                int* height, float** rgb, char* err,
                                                                size_t errCap) {
    try {
        OIIO::ImageBuf buf(path);
        if (!buf.read(0, 0, true, OIIO::TypeDesc::FLOAT)) {
            setError(err, errCap, buf.geterror());
            return 1;
        }
        const OIIO::ImageSpec& spec = buf.spec();
        if (spec.nchannels < 1 || spec.width <= 0 || spec.height <= 0) {
            setError(err, errCap, "the image has no pixels or no channels");
            return 1;
        }
        size_t n = size_t(spec.width) * size_t(spec.height) * 3;
        float* out = static_cast<float*>(std::malloc(n * sizeof(float)));
        if (!out) {
            setError(err, errCap, "out of memory");
            return 1;
        }
        for (int y = 0; y < spec.height; ++y)
            for (int x = 0; x < spec.width; ++x) {
                float px[4] = {0, 0, 0, 0};
                buf.getpixel(spec.x + x, spec.y + y, px, std::min(spec.nchannels, 4));
                float* o = out + (size_t(y) * size_t(spec.width) + size_t(x)) * 3;
                o[0] = px[0];
                o[1] = spec.nchannels >= 3 ? px[1] : px[0];
                o[2] = spec.nchannels >= 3 ? px[2] : px[0];
            }
        *width = spec.width;
        *height = spec.height;
        *rgb = out;
        return 0;
    } catch (const std::exception& e) {
        setError(err, errCap, e.what());
        return 1;
    }
}

__attribute__((visibility("default"))) void tessera_imageio_free(float* rgb) { std::free(rgb); }

}  // extern "C"
