// The one way tests load one of the project's scenes: scenes/cbox/FILE at side x side pixels
// (the files are square), with another integrator and sampler when named. Tests that need a
// scene of their own making (split_test's filters, the stability cases) write its XML.
#pragma once

#include <memory>
#include <string>

#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace testscenes {

inline std::shared_ptr<tessera::Scene> projectScene(const std::string& file,
                                                    const std::string& integrator, int side,
                                                    const std::string& sampler = "") {
    tessera::ParseOptions po;
    po.integratorOverride = integrator;
    po.samplerOverride = sampler;
    po.widthOverride = po.heightOverride = side;
    return tessera::loadScene(std::string(TESSERA_SCENES_DIR) + "/cbox/" + file, po);
}

}  // namespace testscenes
