// Shared machinery of the stability suite: the result table, scene generation into a work
// folder, rendering, and the statistics every statistical case uses.
//
// Significance: every statistical row is a two-sided test at level kAlpha = 1e-3 (blocks or
// several estimates inside one row are Šidák-corrected to that level). About 90 rows are
// statistical, so a correct renderer would fail some row for about 9% of all seed choices;
// every seed is fixed, so a given build gives the same verdict on every run, and a change
// that flips a row deserves a look at its numbers before any reseeding.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tessera/image.h"
#include "tessera/render/core/vector.h"

namespace tessera {
class Scene;
struct Ray3f;
}  // namespace tessera

namespace stab {

using namespace tessera;

constexpr double kAlpha = 1e-3;

struct Row {
    std::string caseId;  // case number (docs/stability.md) and short name
    std::string expected, measured, tolerance;
    uint64_t invalid = 0;
    bool pass = false;
};
void record(const Row& r);
const std::vector<Row>& rows();
std::string markdownTable();
std::string textTable();

// Folder (created on demand) that the current case's generated scenes and renders go to.
std::string workDir();
void setWorkDir(const std::string& d);

// A triangle soup for OBJ output; normals optional (one per vertex when present).
struct MeshData {
    std::vector<Point3f> p;
    std::vector<Normal3f> n;
    std::vector<std::array<uint32_t, 3>> f;
    void addQuad(Point3f a, Point3f b, Point3f c, Point3f d);  // a b c d counter-clockwise
    void append(const MeshData& o);
    MeshData transformed(float scale, Vector3f translate) const;
    MeshData flipped() const;  // reversed winding, normals kept
    void setFaceNormals(bool inward = false);
};
void writeObj(const std::string& path, const MeshData& m);
std::string fmtf(double v);  // shortest round-trip text of a float
std::string vec(const Vector3f& v);

// Writes `xml` to workDir()/name.xml and loads it.
std::shared_ptr<Scene> loadGenerated(const std::string& name, const std::string& xml);

struct RenderResult {
    Image img;
    uint64_t invalid = 0;
};
RenderResult render(const Scene& scene, uint64_t seed, uint64_t spp = 0);

// Mean of Li along one ray over n samples (channel average), with its standard error, and
// the closest-hit rays each Li call traced (Accel's ray counters, summed over threads: exact
// here, nothing else traces while this runs; for the path tracers one per path segment,
// the camera segment included), their mean and sample variance over all n calls.
struct Estimate {
    double mean = 0, se = 0;
    uint64_t invalid = 0, n = 0;
    double raysMean = 0, raysVar = 0;
};
Estimate estimateLi(const Scene& scene, const Ray3f& ray, uint64_t n, uint64_t seed);

// Two independent renders of what should be the same image: the image is cut into
// blocks x blocks regions and the mean difference of each is z-tested against the standard
// error estimated from the difference itself (pixels are independent), Šidák-corrected so
// the whole comparison has level kAlpha. `maxAbsZ` is the worst block.
struct Comparison {
    double maxAbsZ = 0, zCrit = 0, meanA = 0, meanB = 0, relDiff = 0;
    bool pass = false;
};
Comparison compareRenders(const Image& a, const Image& b, int blocks = 4);

// Runs a shell command, returns its combined output and sets `status` to its exit code.
std::string runCommand(const std::string& cmd, int& status);
// Paths from the command line: the tessera client and the repository's scenes/ folder.
std::string& tesseraBinary();
std::string& scenesDir();

// Two-sided normal critical value for level alpha split over m tests (Šidák).
double zCritical(double alpha, int m = 1);
double imageMean(const Image& img);

}  // namespace stab
