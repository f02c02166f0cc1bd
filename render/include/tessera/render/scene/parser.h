// Nori-format scene XML → objects. Every error carries file:line:column.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "tessera/render/camera/convention.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class Scene;

struct ParseOptions {
    // Replaces the scene's integrator (by Nori name), e.g. `--integrator direct_mis`.
    std::string integratorOverride;
    // Replaces the scene's sampler (by Nori name), e.g. `--sampler sobol`. The replacement
    // keeps the scene's sampleCount; the old sampler's other parameters are dropped.
    std::string samplerOverride;
    // Replaces the sampler's sampleCount when nonzero.
    uint32_t sampleCountOverride = 0;
    // Replaces the camera's width and height when both are nonzero (e.g. `--resolution`),
    // for quick previews and smoke tests; the field of view stays horizontal.
    int widthOverride = 0, heightOverride = 0;
    // How film x maps onto camera space (see CameraConvention); an explicit choice of the
    // user's, never inferred from the scene.
    CameraConvention cameraConvention = CameraConvention::Nori;
    // Builds the compact BVH (less memory, slower tracing; see BvhLayout).
    bool compactBvh = false;
    // Reads the scene for its facts only (camera, sampler, integrator, filter, the files it
    // names), every check included, but builds no BVH: for a scene that is not rendered here.
    bool factsOnly = false;
};

// Parses a file whose root is <scene> or <test>.
std::shared_ptr<Object> loadSceneFile(const std::string& path, const ParseOptions& opts = {});
// As above, from a string (for tests); `name` is used in messages, `baseDir` for file names.
std::shared_ptr<Object> loadSceneString(const std::string& xml, const std::string& name,
                                        const std::string& baseDir, const ParseOptions& opts = {});
// Parses and requires a <scene> root.
std::shared_ptr<Scene> loadScene(const std::string& path, const ParseOptions& opts = {});

// The files a scene references (every string property called "filename"), resolved against
// the scene's folder, in document order without repeats. Reads only the XML.
std::vector<std::string> listReferencedFiles(const std::string& path);

}  // namespace tessera
