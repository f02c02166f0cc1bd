#include "tile_check.h"

#include <fmt/format.h>

#include <cmath>

namespace tessera::coord {

namespace {
// Far above any radiance a renderer produces, far below float's limit (3.4e38).
constexpr double kMaxValuePerWeight = 1e30;
}  // namespace

Rect regionOf(const Rect& tile, int border, int w, int h) {
    return tile.expanded(border).intersect(Rect{0, 0, w, h});
}

std::string checkDataWindow(const TileContract& c, const Rect& win) {
    const Rect allowed = regionOf(c.tile, kMaxFilterBorder, c.imageWidth, c.imageHeight);
    const bool fits = c.region ? win == *c.region : allowed.contains(win) && win.contains(c.tile);
    if (fits) return {};
    std::string want = c.region ? fmt::format("({}, {})–({}, {})", c.region->x0, c.region->y0,
                                              c.region->x1, c.region->y1)
                                : fmt::format(
                                      "the tile ({}, {})–({}, {}) and at most {} pixels "
                                      "around it",
                                      c.tile.x0, c.tile.y0, c.tile.x1, c.tile.y1, kMaxFilterBorder);
    return fmt::format(
        "the tile's data window ({}, {})–({}, {}) does not fit the unit: {} "
        "expected",
        win.x0, win.y0, win.x1, win.y1, want);
}

std::string checkTileResult(const TileContract& c, const WeightedTile& t) {
    if (t.imageWidth != c.imageWidth || t.imageHeight != c.imageHeight)
        return fmt::format("tile is of a {}x{} image, the job's is {}x{}", t.imageWidth,
                           t.imageHeight, c.imageWidth, c.imageHeight);
    if (!(t.tile == c.tile)) return "tile rectangle does not match the unit";
    if (t.sampleBegin != c.sampleBegin || t.sampleEnd != c.sampleEnd)
        return "tile sample range does not match the unit";
    if (std::string bad = checkDataWindow(c, t.region); !bad.empty()) return bad;
    if (t.rgbw.size() != t.pixelCount() * 4 || t.count.size() != t.pixelCount())
        return "tile buffers do not match its region";
    const uint64_t n = c.sampleEnd - c.sampleBegin;
    if (t.invalidSamples > n * uint64_t(c.tile.area()))
        return fmt::format("tile reports {} invalid samples of {}", t.invalidSamples,
                           n * uint64_t(c.tile.area()));
    // A pixel's Σ w gathers the samples of the pixels within the filter's reach, (2b + 3)²
    // of them at most, each with a weight in [min, max] (separable: products of 1-D values).
    const int border = std::max({t.tile.x0 - t.region.x0, t.tile.y0 - t.region.y0,
                                 t.region.x1 - t.tile.x1, t.region.y1 - t.tile.y1, 0});
    const double reach = double(2 * border + 3) * double(2 * border + 3) * double(n);
    double wLo = c.weightsKnown ? std::min(0.0, double(c.weightMin)) * reach * 1.01 - 1e-3 : 0;
    double wHi = c.weightsKnown ? double(c.weightMax) * reach * 1.01 + 1e-3 : 0;
    const bool nonNegative = c.weightsKnown && c.weightMin >= 0;
    if (c.weightsKnown && c.importance) {
        // Only the pixel's own samples: per valid sample its weight (a non-negative filter)
        // or 1 (negative lobes).
        const double valid = double(n - std::min<uint64_t>(n, t.invalidSamples));
        wLo = (nonNegative ? double(c.weightMin) : 1.0) * valid * (1 - 1e-5) - 1e-3;
        wHi = (nonNegative ? double(c.weightMax) : 1.0) * double(n) * (1 + 1e-5) + 1e-3;
    }
    for (int y = t.region.y0; y < t.region.y1; ++y)
        for (int x = t.region.x0; x < t.region.x1; ++x) {
            const size_t i = t.index(x, y);
            const float* p = &t.rgbw[i * 4];
            auto at = [&] { return fmt::format("pixel ({}, {})", x, y); };
            for (int k = 0; k < 4; ++k) {
                if (!std::isfinite(p[k]))
                    return fmt::format("{} holds a non-finite {}", at(), "RGBW"[k]);
                if (nonNegative && p[k] < 0)
                    return fmt::format(
                        "{} holds a negative {} ({}) although the filter has no "
                        "negative weights",
                        at(), "RGBW"[k], p[k]);
            }
            // Each channel's value per unit weight, which is what a merge of such tiles
            // averages (a mediant cannot exceed the largest of its parts): bounded, so that
            // the merged float image stays finite. A pixel without weight holds nothing.
            for (int k = 0; k < 3; ++k)
                if (std::abs(double(p[k])) > kMaxValuePerWeight * std::abs(double(p[3])))
                    return fmt::format(
                        "{} holds {} = {} with a weight of {}: beyond {:g} per "
                        "unit weight",
                        at(), "RGB"[k], p[k], p[3], kMaxValuePerWeight);
            if (c.weightsKnown && (p[3] < wLo || p[3] > wHi))
                return fmt::format(
                    "{} has a weight of {}, beyond what {} samples of the filter "
                    "can splat",
                    at(), p[3], n);
            const uint64_t want = c.tile.contains(x, y) ? n : 0;
            if (t.count[i] != want)
                return fmt::format("{} counts {} samples; the unit has {} there", at(), t.count[i],
                                   want);
        }
    return {};
}

std::string decodeResult(const TileContract& c, const std::string& exr, WeightedTile* out) {
    try {
        // One walk of the header: the window is checked before the pixels are allocated.
        *out = decodeTileExr(exr, [&](const Rect& window) { return checkDataWindow(c, window); });
        return checkTileResult(c, *out);
    } catch (const std::exception& e) {
        return e.what();
    }
}

}  // namespace tessera::coord
