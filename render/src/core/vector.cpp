#include "tessera/render/core/vector.h"

#include <fmt/format.h>

namespace tessera {

std::string toString(const Vec3f& v) { return fmt::format("[{}, {}, {}]", v.x, v.y, v.z); }
std::string toString(const Color3f& c) { return fmt::format("[{}, {}, {}]", c.r, c.g, c.b); }

}  // namespace tessera
