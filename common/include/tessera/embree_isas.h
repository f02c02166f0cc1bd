// Which of Embree's code paths this process can run and which one it traces with, for
// --version and a worker's host facts. Only for binaries that link Embree (the client and
// the worker): the coordinator traces no rays.
#pragma once

#include <embree3/rtcore.h>

#include <cstdlib>
#include <string>
#include <vector>

namespace tessera {

// The paths Embree accepts on this CPU with this build, narrowest first: a device forced to
// one it was built without or the CPU lacks is refused.
inline std::vector<std::string> embreeIsasRunnable() {
    std::vector<std::string> out;
    for (const char* isa : {"sse2", "sse4.2", "avx", "avx2", "avx512"})
        if (RTCDevice d = rtcNewDevice((std::string("isa=") + isa).c_str())) {
            out.push_back(isa);
            rtcReleaseDevice(d);
        }
    return out;
}

// The path in use: the one forced (`forced`, else TESSERA_EMBREE_ISA), else the widest
// runnable one, which is what Embree picks by itself.
inline std::string embreeIsaInUse(const std::string& forced = "") {
    if (!forced.empty()) return forced;
    if (const char* env = std::getenv("TESSERA_EMBREE_ISA"); env && *env) return env;
    const std::vector<std::string> runnable = embreeIsasRunnable();
    return runnable.empty() ? "none" : runnable.back();
}

// "avx2 in use; runnable here: sse2 sse4.2 avx avx2", for versionReport.
inline std::string embreeIsaSummary(const std::string& forced = "") {
    std::string runnable;
    for (const std::string& isa : embreeIsasRunnable())
        runnable += (runnable.empty() ? "" : " ") + isa;
    return embreeIsaInUse(forced) +
           " in use; runnable here: " + (runnable.empty() ? "none" : runnable);
}

}  // namespace tessera
