// What the coordinator takes from a job's scene file itself (the manifest's scene blob, which it
// holds) rather than from the client's word: the camera's reconstruction filter, from which
// each unit's tile region and the sign of its values follow (tile_check.h), and the
// integrator's training parameters, from which a path_guided job's training follows. A light
// read of the XML, not the renderer's parse: it finds what a worker's parse of the same bytes
// uses, and refuses only what keeps it from knowing that; every other error of the scene is
// the workers' to report, with its file and line.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "tessera/filter_shape.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

// Larger scene files are refused at submission: the coordinator reads the whole file.
inline constexpr uint64_t kMaxSceneXmlBytes = uint64_t(64) << 20;

// The filter of the scene `xml` (the manifest names it `file`): the <rfilter> of the first
// <camera> of the root <scene>, with its float parameters; Nori's default Gaussian (radius 2,
// stddev 0.5) for a camera without one, or a scene without a camera (which no worker renders).
// Empty when read (and *out set), else why not as "FILE:LINE: what is wrong".
std::string readSceneFilter(std::string_view xml, const std::string& file, FilterShape* out);

// The root <scene>'s <integrator> as the file names it: its type (empty: none) and its numeric
// parameters, for the integrators whose units the coordinator plans differently (path_guided
// trains: guide_training.h).
struct SceneIntegrator {
    struct Number {
        std::string name;
        double value = 0;
        int line = 0;
    };
    std::string type;
    int line = 0;
    std::vector<Number> numbers;
};
// Empty when read (and *out set), else why not as "FILE:LINE: what is wrong".
std::string readSceneIntegrator(std::string_view xml, const std::string& file,
                                SceneIntegrator* out);

// The facts a job's tiles are checked against (filterBounds).
v1::FilterFacts filterFactsOf(const FilterShape& s);

}  // namespace tessera::coord
