#include "tessera/error.h"

namespace tessera {

std::string SourceLoc::str() const {
    if (line <= 0) return file;
    return fmt::format("{}:{}:{}", file, line, column);
}

}  // namespace tessera
