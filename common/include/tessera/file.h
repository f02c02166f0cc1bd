// Reading a whole file, the one way every program here does it.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace tessera {

// The file's bytes, or std::nullopt when it cannot be opened (a missing scene, PEM file or
// blob each deserve their own message, so the caller words it). Throws tessera::Error when
// the file opens but reading it fails.
std::optional<std::string> readWholeFile(const std::filesystem::path& path);

}  // namespace tessera
