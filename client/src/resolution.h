// `--resolution WxH` of `render` and `submit`: parsing, and what a changed aspect ratio does.
#pragma once

#include <string>

namespace tessera::cli {

// "WxH" with both sides in 1..65536.
bool parseResolution(const std::string& s, int& w, int& h);
// The CLI11 check for the option: empty when `s` parses, else the message.
std::string checkResolution(const std::string& s);
// The image size the scene's camera asks for (Nori's defaults where it says nothing);
// {0, 0} when the XML cannot be read.
std::pair<int, int> sceneImageSize(const std::string& scenePath);
// Empty when w x h keeps the scene's aspect ratio (within 1%), else a warning that says what
// changes: the horizontal field of view stays, so the vertical one follows the new ratio.
std::string aspectWarning(int sceneW, int sceneH, int w, int h);

}  // namespace tessera::cli
