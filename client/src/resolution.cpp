#include "resolution.h"

#include <fmt/format.h>

#include <cmath>
#include <pugixml.hpp>

namespace tessera::cli {

bool parseResolution(const std::string& s, int& w, int& h) {
    size_t x = s.find_first_of("xX");
    if (x == std::string::npos || x == 0 || x + 1 >= s.size()) return false;
    auto num = [](const std::string& t, int& out) {
        if (t.empty() || t.size() > 5 || t.find_first_not_of("0123456789") != std::string::npos)
            return false;
        out = std::stoi(t);
        return out >= 1 && out <= 65536;
    };
    return num(s.substr(0, x), w) && num(s.substr(x + 1), h);
}

std::string checkResolution(const std::string& s) {
    int w = 0, h = 0;
    return parseResolution(s, w, h) ? std::string()
                                    : "expected WxH with both in 1..65536, got \"" + s + "\"";
}

std::pair<int, int> sceneImageSize(const std::string& scenePath) {
    pugi::xml_document doc;
    if (!doc.load_file(scenePath.c_str())) return {0, 0};
    int w = 1280, h = 720;  // Nori's perspective camera defaults
    if (auto n = doc.select_node("//camera/integer[@name='width']"))
        w = n.node().attribute("value").as_int();
    if (auto n = doc.select_node("//camera/integer[@name='height']"))
        h = n.node().attribute("value").as_int();
    return {w, h};
}

std::string aspectWarning(int sceneW, int sceneH, int w, int h) {
    if (sceneW <= 0 || sceneH <= 0 || w <= 0 || h <= 0) return {};
    const double from = double(sceneW) / sceneH, to = double(w) / h;
    if (std::fabs(to / from - 1.0) <= 0.01) return {};
    return fmt::format(
        "--resolution {}x{} changes the aspect ratio from {:.3g} (the scene's "
        "{}x{}) to {:.3g}: the horizontal field of view stays, so the image shows "
        "{} vertically",
        w, h, from, sceneW, sceneH, to, to > from ? "less" : "more");
}

}  // namespace tessera::cli
