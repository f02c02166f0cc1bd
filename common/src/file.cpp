#include "tessera/file.h"

#include <fstream>
#include <sstream>

#include "tessera/error.h"

namespace tessera {

std::optional<std::string> readWholeFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return std::nullopt;
    std::ostringstream ss;
    ss << in.rdbuf();
    if (in.bad()) throwError("cannot read {}", path.string());
    return std::move(ss).str();
}

}  // namespace tessera
