// Convergence logs: how the error of a render falls with time, one record per merged pass.
// Local renders and farm jobs write the same CSV format (docs/convergence.md), so that
// `tessera report` reads either.
#pragma once

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace tessera {

inline constexpr double kNoValue = std::numeric_limits<double>::quiet_NaN();
inline bool hasValue(double v) { return !std::isnan(v); }

struct ConvergenceRecord {
    uint64_t pass = 0;            // index of the merged pass (0-based)
    double seconds = 0;           // wall clock since the start of the render or job
    double cpuSeconds = 0;        // CPU time spent rendering (all threads, all workers)
    double spp = 0;               // mean samples per pixel reached
    double sppMin = 0;            // lowest samples per pixel (differs from spp when adaptive)
    uint64_t samples = 0;         // camera samples in total
    double estRelMSE = kNoValue;  // estimate without a reference (job::JobImage)
    // Whether estRelMSE can be trusted (job::JobImage::reliable): 1 or 0; -1 (an empty
    // field) when not known, as in a log written before the column was.
    int estReliable = -1;
    double relMSE = kNoValue;  // against the reference, when there is one
    double mse = kNoValue;
    uint64_t invalidSamples = 0;
    std::string curve;  // set by readConvergenceLog (a merged CSV holds several curves)
};

// Written as `# key=value` lines before the CSV header.
struct ConvergenceMeta {
    std::string scene, integrator, reference;
    double referenceSelfRelMSE = kNoValue;  // the reference's own noise (split halves)
    std::string label;                      // curve name in reports; default: integrator
    std::string source = "render";          // "render" or "farm"
    std::string image;                      // the output EXR, relative to the log's folder
    // Seconds of training before the first pass (integrators that train, e.g. path_guided):
    // part of every record's `seconds`, none of its samples part of the image.
    double trainingSeconds = kNoValue;
    std::string curveName() const { return label.empty() ? integrator : label; }
};

struct ConvergenceLog {
    ConvergenceMeta meta;
    std::vector<ConvergenceRecord> records;
    std::string path;
};

// Appends records to a CSV file, flushing every line so that a log of an interrupted render
// (or a job still running) is readable.
class ConvergenceLogWriter {
public:
    ConvergenceLogWriter() = default;
    ConvergenceLogWriter(const std::string& path, const ConvergenceMeta& meta) { open(path, meta); }
    void open(const std::string& path, const ConvergenceMeta& meta);
    void append(const ConvergenceRecord& r);
    bool isOpen() const { return out_.is_open(); }
    const std::string& path() const { return path_; }

private:
    std::ofstream out_;
    std::string path_;
    ConvergenceMeta meta_;
};

// The CSV header line, documented in docs/convergence.md.
const char* convergenceCsvHeader();
// One CSV line (no newline) for a record of a curve.
std::string convergenceCsvLine(const ConvergenceMeta& m, const ConvergenceRecord& r);

// Reads a log; throws tessera::Error naming file:line on anything malformed.
ConvergenceLog readConvergenceLog(const std::string& path);

// CPU seconds this process has used so far (all threads).
double processCpuSeconds();

// ---- Analysis used by `tessera report` ------------------------------------------------
// A curve: error against seconds, both positive, in increasing time.
struct CurvePoint {
    double seconds = 0, error = 0;
    // False for a live estimate its log marks as not reliable (est_reliable 0).
    bool reliable = true;
};
// Points of a log with a usable error: the true relMSE when present, else the estimate.
// `usedTrue` says which (true only if every point has a true relMSE).
std::vector<CurvePoint> curvePoints(const ConvergenceLog& log, bool* usedTrue = nullptr);
// Least-squares slope of log(error) against log(seconds); nullopt with fewer than 2 points.
std::optional<double> fitLogLogSlope(const std::vector<CurvePoint>& pts);
// Error at time t, interpolated linearly in log-log between the bracketing points; nullopt
// outside [first, last].
std::optional<double> errorAtTime(const std::vector<CurvePoint>& pts, double t);
// First time the error reaches `target`, interpolated linearly in log-log between the two
// points around the crossing; nullopt if never reached.
std::optional<double> timeToError(const std::vector<CurvePoint>& pts, double target);

}  // namespace tessera

namespace tessera {

// Half-split files of a reference: REF.half0.exr and REF.half1.exr beside REF.exr, written by
// `tessera render --write-halves` (each from a disjoint half of the passes).
std::string referenceHalfPath(const std::string& reference, int half);
// The reference's own expected relMSE against the converged image, from its two halves:
// relMSE(h0, h1) estimates v0 + v1 (per unit of the error metric) and the full reference,
// with n0 + n1 samples, has v = (v0 + v1) · n0·n1 / (n0 + n1)²; n0, n1 are read from the
// halves' tessera.spp metadata (equal halves: relMSE(h0, h1) / 4). NaN when the halves are
// absent.
double referenceSelfRelMSE(const std::string& reference);

}  // namespace tessera
