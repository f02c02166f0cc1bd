// What a binary says about itself (--version, a worker's registration): the release, the
// git commit it was configured from and the instruction sets its compiler targeted.
#pragma once

#include <string>

namespace tessera {

// The project's version, e.g. "0.1.0".
const char* buildVersion();
// The commit of the source tree at configure time (12 hex digits); "unknown" for a tree
// that is not a git checkout (a container build from a copy).
const char* buildCommit();
// "0.1.0 (commit 41ad2f3fab66)": what workers report and the coordinator compares.
std::string fullVersion();
// The x86 vector extensions the compiler was allowed to use for this binary, e.g.
// "sse2 sse4.2 avx avx2"; Embree picks its own at run time (embree_isas.h).
std::string compiledSimd();
// What --version prints: the program and its full version, then one line each for the
// compiler's targets, Embree's code paths (`embree`, from embree_isas.h where linked) and
// the shading code, which is scalar: there is no SIMD shading code.
std::string versionReport(const std::string& program, const std::string& embree);

}  // namespace tessera
