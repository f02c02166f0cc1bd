#pragma once

#include <string>

#include "tessera/render/scene/proplist.h"

namespace tessera {

// Resolves a file name written in a scene against the scene file's folder.
std::string resolveScenePath(const PropertyList& props, const std::string& name);

}  // namespace tessera
