// The header of a job's EXR, final or partial: pbrt-v4's typed attributes (samplesPerPixel,
// renderTimeSeconds, worldToCamera, worldToNDC) beside Tessera's own, each saying what this
// image holds — a partial image its completed passes and the time so far, not the job's goal.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "job.h"

namespace tessera::coord {

namespace fs = std::filesystem;

ExrAttributes Job::metadata(bool partial) const {
    const auto& s = rec.spec;
    const uint64_t spp = partial ? units.sppReached() : s.spp();
    const double seconds = this->seconds();
    const double pixels = std::max(1.0, double(s.width()) * double(s.height()));
    // An ended job's buffer is freed: its record keeps the totals.
    const bool buffer = hasBuffer();
    const uint64_t invalid = buffer ? acc().invalidSamples() : rec.invalidSamples;
    const uint64_t samples = buffer ? acc().totalSamples() : rec.samplesTotal;
    // A target-error job's tiles differ in samples: its count per pixel is the mean it got,
    // and the cap it could have reached is said apart.
    const double meanSpp = double(samples) / pixels;
    const int sppShown = units.adaptive() ? int(std::lround(meanSpp)) : int(spp);
    ExrAttributes m{{"tessera.integrator", s.integrator_name()},
                    {"tessera.spp", sppShown},
                    {"samplesPerPixel", sppShown},
                    {"tessera.seed", std::to_string(s.seed())},
                    {"tessera.renderSeconds", seconds},
                    {"renderTimeSeconds", float(seconds)},
                    {"tessera.invalidSamples", double(invalid)},
                    {"tessera.version", std::string(TESSERA_VERSION)},
                    {"tessera.scene", fs::path(s.manifest().scene().path()).filename().string()},
                    {"tessera.job", rec.id}};
    if (partial || units.adaptive()) m["tessera.meanSpp"] = meanSpp;
    if (units.adaptive()) {
        m["tessera.maxSpp"] = int(s.spp());
        m["tessera.sppMin"] = int(units.sppMin());
        m["tessera.sppMax"] = int(units.sppMax());
    }
    if (partial) {
        m["tessera.partial"] = 1;
        m["tessera.unitsDone"] = int(units.done());
    }
    if (errorEstimate >= 0) {
        m["tessera.estRelMSE"] = errorEstimate;
        // Never an estimate without whether it can be trusted.
        m["tessera.estReliable"] = estimateReliability == v1::ESTIMATE_RELIABILITY_RELIABLE ? 1 : 0;
    }
    if (units.adaptive()) m["tessera.targetError"] = s.target_error();
    if (s.world_to_camera_size() == 16 && s.world_to_ndc_size() == 16) {
        Matrix44f w2c, ndc;
        for (int i = 0; i < 16; ++i) {
            w2c[size_t(i)] = s.world_to_camera(i);
            ndc[size_t(i)] = s.world_to_ndc(i);
        }
        m["worldToCamera"] = w2c;
        m["worldToNDC"] = ndc;
    }
    return m;
}

}  // namespace tessera::coord
