// Blobs the JobSpec fuzzer's coordinator holds and its seeds name by digest.
#pragma once

#include <string>
#include <vector>

namespace tessera::fuzzing {

inline const std::vector<std::string>& seedBlobs() {
    static const std::vector<std::string> b = {
        "<scene>\n  <integrator type=\"normals\"/>\n  <camera type=\"perspective\"/>\n</scene>\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"};
    return b;
}

}  // namespace tessera::fuzzing
