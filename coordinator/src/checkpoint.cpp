#include "checkpoint.h"

#include <fmt/format.h>

#include <cstring>

#include "journal.h"

namespace tessera::coord {

namespace {

constexpr uint32_t kMagic = 0x4b435354;  // "TSCK"
constexpr uint32_t kVersion = 2;
constexpr size_t kHeader = 16, kHeaderV1 = 12;

}  // namespace

std::string encodeCheckpoint(const std::vector<bool>& merged, std::string_view estimator) {
    const uint32_t n = uint32_t(merged.size());
    std::string bytes(kHeader + (n + 7) / 8, '\0');
    bytes.reserve(bytes.size() + estimator.size());
    auto put32 = [&](size_t off, uint32_t v) { std::memcpy(&bytes[off], &v, 4); };
    put32(0, kMagic);
    put32(4, kVersion);
    put32(8, n);
    for (uint32_t u = 0; u < n; ++u)
        if (merged[u]) bytes[kHeader + u / 8] |= char(1 << (u % 8));
    bytes.append(estimator);
    put32(12, Journal::checksum(bytes.data() + kHeader, bytes.size() - kHeader));
    return bytes;
}

std::string decodeCheckpoint(const std::string& cp, uint32_t n, Checkpoint* out) {
    uint32_t magic = 0, version = 0, units = 0, crc = 0;
    if (cp.size() >= kHeaderV1) {
        std::memcpy(&magic, &cp[0], 4);
        std::memcpy(&version, &cp[4], 4);
        std::memcpy(&units, &cp[8], 4);
    }
    if (magic == kMagic && version == 1)
        return "it was written without a checksum (version 1), so its contents cannot be "
               "verified";
    if (magic != kMagic || version != kVersion || cp.size() < kHeader)
        return "it is not a checkpoint of this version";
    std::memcpy(&crc, &cp[12], 4);
    if (units != n || cp.size() < kHeader + (n + 7) / 8)
        return fmt::format("it holds {} units where the job has {}", units, n);
    if (Journal::checksum(cp.data() + kHeader, cp.size() - kHeader) != crc)
        return "its checksum does not match (the file was damaged)";
    out->merged.assign(n, false);
    for (uint32_t u = 0; u < n; ++u) out->merged[u] = cp[kHeader + u / 8] & char(1 << (u % 8));
    out->estimator = std::string_view(cp).substr(kHeader + (n + 7) / 8);
    return {};
}

}  // namespace tessera::coord
