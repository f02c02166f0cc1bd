#include "image_any.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <filesystem>

#include "tessera/error.h"

namespace tessera::cli {

Image readAnyImage(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    if (ext == ".exr" || ext == ".EXR") return readExr(path);
    OIIO::ImageBuf buf(path);
    if (!buf.read(0, 0, true, OIIO::TypeDesc::FLOAT))
        throwError("cannot read {}: {}", path, buf.geterror());
    const OIIO::ImageSpec& spec = buf.spec();
    if (spec.nchannels < 1) throwError("{} has no channels", path);
    // 8-bit formats store sRGB-encoded values: compare in linear light.
    if (spec.format.basetype == OIIO::TypeDesc::UINT8 || spec.format.basetype == OIIO::TypeDesc::UINT16) {
        OIIO::ImageBuf lin;
        if (OIIO::ImageBufAlgo::colorconvert(lin, buf, "sRGB", "linear")) buf = std::move(lin);
    }
    Image img(spec.width, spec.height);
    for (int y = 0; y < spec.height; ++y)
        for (int x = 0; x < spec.width; ++x) {
            float px[4] = {0, 0, 0, 0};
            buf.getpixel(spec.x + x, spec.y + y, px, std::min(spec.nchannels, 4));
            float* o = img.at(x, y);
            o[0] = px[0];
            o[1] = spec.nchannels >= 3 ? px[1] : px[0];
            o[2] = spec.nchannels >= 3 ? px[2] : px[0];
        }
    return img;
}

}  // namespace tessera::cli
