#include "tessera/render/scene/resolver.h"

#include <filesystem>

namespace tessera {

std::string resolveScenePath(const PropertyList& props, const std::string& name) {
    std::filesystem::path p(name);
    if (p.is_absolute() || props.baseDir().empty()) return p.string();
    return (std::filesystem::path(props.baseDir()) / p).lexically_normal().string();
}

}  // namespace tessera
