// The meshes of Tessera's Cornell box (scenes/cbox/meshes, relative paths): diffuse walls, a
// mirror sphere, a glass sphere and the area light, as <mesh> elements for a test's own scene
// (its folder: scenes/cbox). The spheres' caustics are where path guiding matters.
#pragma once

#include <fmt/format.h>

#include <string>
#include <utility>

namespace testscenes {

inline std::string causticBoxMeshes() {
    const std::pair<const char*, const char*> m[] = {
        {"floor",
         "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.73 0.71 0.68\"/></bsdf>"},
        {"ceiling",
         "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.73 0.71 0.68\"/></bsdf>"},
        {"back", "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.73 0.71 0.68\"/></bsdf>"},
        {"left",
         "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.63 0.065 0.05\"/></bsdf>"},
        {"right",
         "<bsdf type=\"diffuse\"><color name=\"albedo\" value=\"0.12 0.45 0.15\"/></bsdf>"},
        {"sphere1", "<bsdf type=\"mirror\"/>"},
        {"sphere2", "<bsdf type=\"dielectric\"/>"},
        {"light",
         "<emitter type=\"area\"><color name=\"radiance\" value=\"18 18 18\"/></emitter>"}};
    std::string meshes;
    for (auto [name, body] : m)
        meshes += fmt::format(
            "<mesh type=\"obj\"><string name=\"filename\" value=\"meshes/{}.obj\"/>{}</mesh>\n",
            name, body);
    return meshes;
}

}  // namespace testscenes
