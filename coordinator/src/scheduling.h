// What the scheduler decides without the farm's state, tested on its own: which job a
// worker's next unit comes from, how many samples a pass of a uniform job gets and how large
// its tiles are. Which tiles of a target-error job get more passes is the job model's
// (tessera/job/refinement.h). The Scheduler (scheduler.h) applies these.
#pragma once

#include <google/protobuf/repeated_ptr_field.h>

#include <cstdint>
#include <string>
#include <vector>

#include "tessera/tiling.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

// Units one LeaseWork or CompleteWork hands out at most, and leases one worker may hold at
// once (what one heartbeat renews): a worker that asks for more hoards nothing.
inline constexpr uint32_t kMaxUnitsPerCall = 256;
inline constexpr uint32_t kMaxLeasesPerWorker = 1024;
// Leases a worker may hold per render thread it declared, whatever it merged: one unit being
// rendered, one queued behind it and results on their way back.
inline constexpr uint32_t kLeasesPerThread = 4;
// Results one CompleteWork may carry (announced at registration).
inline constexpr uint32_t kMaxResultsPerCall = 64;

// Leases one worker may hold: kLeasesPerThread per declared thread, or the units it merged
// over the last lease TTL if that is more (a worker of fast units keeps as many busy while
// its results are in flight), at most kMaxLeasesPerWorker. Units beyond what it renders in a
// TTL would only wait on it while other workers idle.
uint32_t leaseBound(int64_t threads, double mergedPerTtl);

// A job competing for a worker's next unit.
struct JobRank {
    int priority = 0;
    uint64_t served = 0;  // units handed out so far
    uint64_t order = 0;   // submission order
};
// Whether `a` is served before `b`: the higher priority; among equal priorities the job
// served fewer units (they share the farm), then the older one.
bool ranksBefore(const JobRank& a, const JobRank& b);

// The samples per pass of a uniform job of `spp` samples in `tiles` tiles of `tilePixels`
// pixels, so that one unit takes about `unitSeconds` at `samplesPerSecond` (one worker's rate
// on one unit): at least ceil(spp / 8) (the default split, also what an unknown rate gives),
// and coarse only as long as the job keeps at least four passes (the live error estimate is
// trustworthy from four, and the convergence log needs points to plot) and two units per
// online worker. The image does not depend on the split.
uint64_t passSppForUnitTime(uint64_t spp, uint64_t tilePixels, uint64_t tiles,
                            double samplesPerSecond, double unitSeconds, uint32_t workersOnline);

// The side of a uniform job's tiles when its client left it to the coordinator: 32 pixels,
// doubled up to 128 while a unit of `passSpp` samples per pixel still lasts at most
// `unitSeconds` at `samplesPerSecond` and a pass keeps at least four units per online render
// thread (the pass spread over the farm, a short tail). Each unit costs the coordinator two
// calls, a decode, a journal record and a merge whatever its size: fast units are cheaper
// larger. The image does not depend on the tiles.
int tileSizeForUnitTime(int width, int height, uint64_t passSpp, double samplesPerSecond,
                        double unitSeconds, uint32_t threadsOnline);

// Tags (pools) a worker has or a job requires: at most kMaxTags, each 1 to kMaxTagBytes of
// letters, digits and "-_.:" (what a flag and a listing show without quoting).
inline constexpr int kMaxTags = 32;
inline constexpr size_t kMaxTagBytes = 64;
// Empty when every tag is one, else what is wrong (`what`: "worker tag", "required tag").
std::string checkTags(const google::protobuf::RepeatedPtrField<std::string>& tags,
                      const char* what);
// Whether a worker with `has` may take a job that requires `wants`: it has every one.
bool hasTags(const std::vector<std::string>& has,
             const google::protobuf::RepeatedPtrField<std::string>& wants);

// Render rates are learnt per scene and integrator.
std::string unitRateKey(const v1::JobSpec& s);
// What sizes a uniform job's units: the measured rate of its scene (0: none yet) and the
// farm online.
struct UnitSizing {
    double samplesPerSecond = 0;
    double unitSeconds = 0;  // the target; 0: sizing off
    uint32_t workersOnline = 0, threadsOnline = 0;
};
// A uniform job whose client left pass_spp at 0 gets passes that last about the unit time
// (passSppForUnitTime); if `tileFree` (its client left the tile size to the coordinator) its
// tiles too (tileSizeForUnitTime). False: left as it is (no rate yet, not uniform, sizing
// off).
bool sizeToUnitTime(v1::JobSpec* spec, bool tileFree, const UnitSizing& sizing);

}  // namespace tessera::coord
