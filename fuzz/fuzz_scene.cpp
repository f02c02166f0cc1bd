// Scene XML parser: any input either loads or throws tessera::Error (SceneError); a crash,
// a sanitizer report, an uncaught exception of another type or a hang is a finding.
// Relative file names resolve against $TESSERA_FUZZ_BASEDIR (run.sh fills it with the seed
// scenes' meshes), so that mutated scenes get past mesh loading into the rest of the build.
#include <spdlog/spdlog.h>

#include <cstdlib>
#include <string>

#include "tessera/error.h"
#include "tessera/render/scene/parser.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string base = [] {
        spdlog::set_level(spdlog::level::off);
        const char* d = std::getenv("TESSERA_FUZZ_BASEDIR");
        return std::string(d ? d : ".");
    }();
    try {
        tessera::loadSceneString(std::string(reinterpret_cast<const char*>(data), size), "fuzz.xml",
                                 base);
    } catch (const tessera::Error&) {
    }
    return 0;
}
