// What a client may submit: the checks of a JobSpec before the coordinator allocates
// anything for it, and the memory its merge buffers will take. Every refusal names the flag
// that sets the limit, or says which field is wrong.
#pragma once

#include <grpcpp/support/status.h>

#include <cstdint>
#include <functional>
#include <string>

#include "tessera/farm/common.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

// What one submission may ask for. Each is a flag of tessera-coordinator (see main.cpp);
// a request beyond one is refused with RESOURCE_EXHAUSTED or INVALID_ARGUMENT naming it.
struct Limits {
    int maxResolution = 16384;  // pixels per side
    uint64_t maxSpp = uint64_t(1) << 20;
    uint32_t maxFilesPerJob = 10000;  // scene + meshes + textures
    uint64_t maxBlobBytes = uint64_t(4) << 30;
    uint64_t maxJobBytes = uint64_t(16) << 30;  // all files of one job
    uint32_t maxActiveJobsPerClient = 100;      // queued or running
    // A spec's serialized size: a manifest of maxFilesPerJob files with paths of a few
    // hundred bytes fits; what it keeps for an ended job is bounded by it.
    uint64_t maxSpecBytes = uint64_t(8) << 20;
    // Merge buffers (jobMemoryBytes) of one job, and of all queued and running jobs together;
    // 0: half of this machine's memory (physicalMemoryBytes() / 2).
    uint64_t maxJobMemory = 0;
    uint64_t maxMemory = 0;
};

// Fixed bounds on what clients and workers name: every string a peer sets is bounded, so no
// listing or log line can be blown up by one submission.
inline constexpr size_t kMaxNameBytes = 256;          // job name
inline constexpr size_t kMaxIdentifierBytes = 128;    // integrator names, worker name/version
inline constexpr size_t kMaxMessageTextBytes = 2048;  // a worker's failure message (cut)

uint64_t physicalMemoryBytes();
// The limits with their defaults filled in.
Limits resolveLimits(Limits l);

// Bytes the coordinator holds for a job at most: its merge buffers (the job image's per-pixel
// sums, about 136 bytes a pixel, and each tile's own sums over its region), one resolved
// image for results and previews, the tiles being decoded, and a path_guided job's training.
uint64_t jobMemoryBytes(const v1::JobSpec& spec);

// Empty when `s` is printable text of at most `max` bytes, else what is wrong with it.
std::string checkText(const std::string& s, size_t max, const char* what);
// Empty when `p` is a canonical relative path inside the scene's folder, else what is wrong:
// farm::manifestPathProblem, the rule workers apply when they materialise the files.
std::string checkManifestPath(const std::string& p);

// A blob's bytes; throws when it cannot be read.
using BlobReader = std::function<std::string(const Digest&)>;

// Checks everything of a submission that does not depend on the coordinator's state except
// the blobs: sizes, counts, strings, paths and the memory bound of one job; drops the fields
// it does not know. Fills the defaults (tile size 32, name from the scene file, pass_spp
// capped at spp) and the filter facts, from the scene file (scene_facts.h) whatever the
// client sent. `hasBlob` says whether a digest has been uploaded, `readBlob` reads it.
grpc::Status checkSpec(v1::JobSpec& spec, const Limits& limits,
                       const std::function<bool(const Digest&)>& hasBlob,
                       const BlobReader& readBlob);

}  // namespace tessera::coord
