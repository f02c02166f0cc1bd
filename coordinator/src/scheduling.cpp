// The scheduler's decisions that need no state (scheduling.h).
#include "scheduling.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>

namespace tessera::coord {

bool ranksBefore(const JobRank& a, const JobRank& b) {
    if (a.priority != b.priority) return a.priority > b.priority;
    if (a.served != b.served) return a.served < b.served;
    return a.order < b.order;
}

uint32_t leaseBound(int64_t threads, double mergedPerTtl) {
    const double byThreads = double(std::max<int64_t>(1, threads)) * kLeasesPerThread;
    const double bound = std::max(byThreads, std::isfinite(mergedPerTtl) ? mergedPerTtl : 0.0);
    return uint32_t(std::min(bound, double(kMaxLeasesPerWorker)));
}

uint64_t passSppForUnitTime(uint64_t spp, uint64_t tilePixels, uint64_t tiles,
                            double samplesPerSecond, double unitSeconds, uint32_t workersOnline) {
    const uint64_t finest = std::max<uint64_t>(1, (spp + 7) / 8);  // makePasses' default
    if (!(samplesPerSecond > 0) || !(unitSeconds > 0) || tilePixels == 0 || tiles == 0)
        return finest;
    const uint64_t minPasses =
        std::max<uint64_t>(4, (2 * uint64_t(workersOnline) + tiles - 1) / tiles);
    const uint64_t coarsest = std::max<uint64_t>(finest, spp / minPasses);
    const double want = unitSeconds * samplesPerSecond / double(tilePixels);
    if (!(want < double(coarsest))) return coarsest;
    return std::clamp<uint64_t>(uint64_t(std::llround(want)), finest, coarsest);
}

std::string checkTags(const google::protobuf::RepeatedPtrField<std::string>& tags,
                      const char* what) {
    if (tags.size() > kMaxTags)
        return fmt::format("{} {}s given; at most {} are accepted", tags.size(), what, kMaxTags);
    for (const std::string& t : tags) {
        if (t.empty() || t.size() > kMaxTagBytes)
            return fmt::format("a {} has {} bytes; 1 to {} are accepted", what, t.size(),
                               kMaxTagBytes);
        const bool printable =
            std::all_of(t.begin(), t.end(), [](unsigned char c) { return c >= 0x20 && c < 0x7f; });
        if (!std::all_of(t.begin(), t.end(), [](unsigned char c) {
                return std::isalnum(c) || (c != 0 && std::strchr("-_.:", c));
            }))
            return fmt::format("the {} {}holds other characters than letters, digits and -_.:",
                               what, printable ? "'" + t + "' " : std::string());
    }
    return {};
}

bool hasTags(const std::vector<std::string>& has,
             const google::protobuf::RepeatedPtrField<std::string>& wants) {
    return std::all_of(wants.begin(), wants.end(), [&](const std::string& t) {
        return std::find(has.begin(), has.end(), t) != has.end();
    });
}

std::string unitRateKey(const v1::JobSpec& s) {
    return s.manifest().scene().digest().sha256() + "/" + s.integrator();
}

bool sizeToUnitTime(v1::JobSpec* spec, bool tileFree, const UnitSizing& sizing) {
    if (spec->pass_spp() != 0 || spec->target_error() != 0 || !(sizing.unitSeconds > 0) ||
        !(sizing.samplesPerSecond > 0))
        return false;
    const uint64_t side = uint64_t(spec->tile_size());
    const uint64_t tiles = ((uint64_t(spec->width()) + side - 1) / side) *
                           ((uint64_t(spec->height()) + side - 1) / side);
    spec->set_pass_spp(passSppForUnitTime(spec->spp(), side * side, tiles, sizing.samplesPerSecond,
                                          sizing.unitSeconds, sizing.workersOnline));
    if (tileFree)
        spec->set_tile_size(tileSizeForUnitTime(spec->width(), spec->height(), spec->pass_spp(),
                                                sizing.samplesPerSecond, sizing.unitSeconds,
                                                sizing.threadsOnline));
    return true;
}

int tileSizeForUnitTime(int width, int height, uint64_t passSpp, double samplesPerSecond,
                        double unitSeconds, uint32_t threadsOnline) {
    constexpr int kDefault = 32, kLargest = 128;
    int side = kDefault;
    if (!(samplesPerSecond > 0) || !(unitSeconds > 0) || passSpp == 0 || width <= 0 || height <= 0)
        return side;
    const uint64_t minTiles = 4 * uint64_t(std::max(1u, threadsOnline));
    const double unitSamples = unitSeconds * samplesPerSecond;
    while (side * 2 <= kLargest) {
        const int next = side * 2;
        const uint64_t tiles =
            uint64_t((width + next - 1) / next) * uint64_t((height + next - 1) / next);
        if (tiles < minTiles || double(next) * double(next) * double(passSpp) > unitSamples) break;
        side = next;
    }
    return side;
}

}  // namespace tessera::coord
