// The format of a running job's checkpoint.bin: which units are merged and the merge
// buffer's state, as of the moment the journal was rotated (see journal.h). Recovery loads
// it and replays the journals written since.
//
// Layout: magic "TSCK", version, unit count, CRC-32 of everything after these 16 bytes, then
// one bit per unit (merged) and job::JobImage::save(). Version 1 had no checksum (12-byte
// header): it is refused, as a damaged one is, since a flipped bit in it would be merged
// unseen into a job that then finishes with a wrong pixel.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace tessera::coord {

std::string encodeCheckpoint(const std::vector<bool>& merged, std::string_view estimator);

struct Checkpoint {
    std::vector<bool> merged;    // one per unit
    std::string_view estimator;  // into the decoded bytes: job::JobImage::load() takes it
};
// Empty when `bytes` is an intact checkpoint of a job of `units` units (and fills *out),
// else why it cannot be used.
std::string decodeCheckpoint(const std::string& bytes, uint32_t units, Checkpoint* out);

}  // namespace tessera::coord
