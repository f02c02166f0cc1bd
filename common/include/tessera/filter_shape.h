// The reconstruction filters' math, without the renderer: each type's 1-D weight, its
// parameters and their defaults and bounds, the border a tile needs and the extremes of the
// separable 2-D weight. The renderer's filters (render/src/filters), the client's filter facts
// and the coordinator's reading of a scene file all use these, so that a tile's expected
// region and weights are computed the same way wherever they are.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace tessera {

enum class FilterType { Box, Tent, Gaussian, Mitchell };

// A filter as a scene file describes it: its type and parameters (only those of its type
// are read; the others keep their defaults).
struct FilterShape {
    FilterType type = FilterType::Gaussian;
    float radius = 2.0f;
    float stddev = 0.5f;                                     // gaussian
    float mitchellB = 1.0f / 3.0f, mitchellC = 1.0f / 3.0f;  // mitchell: "B", "C"
    // Film positions drawn from the filter around each pixel's centre, each sample counting
    // in its own pixel only (filter importance sampling, filter_sampler.h), instead of
    // uniform positions splatted over every pixel the filter reaches. Any type; a scene's
    // <boolean name="importance" value="true"/> (kFilterImportance).
    bool importance = false;
};

// The boolean parameter every type takes (FilterShape::importance).
inline constexpr const char* kFilterImportance = "importance";

// "box", "tent", "gaussian", "mitchell": the rfilter type names of scene files.
const char* filterTypeName(FilterType t);
std::optional<FilterType> filterTypeNamed(std::string_view name);
std::string filterTypeNames();  // "box, gaussian, mitchell, tent", for messages

// A filter of type `t` with every parameter at its default (box 0.5, tent 1, gaussian and
// mitchell 2 pixels of radius).
FilterShape defaultFilterShape(FilterType t);
// What a camera without an rfilter uses: Nori's Gaussian, radius 2, stddev 0.5.
inline FilterShape cameraDefaultFilter() { return defaultFilterShape(FilterType::Gaussian); }

// The float parameters of a type, as scene files name them ("radius" first).
std::vector<const char*> filterParameters(FilterType t);
// The field of `s` a parameter name of its type sets; null for a name its type does not take.
float* filterParameter(FilterShape& s, std::string_view name);

// What is wrong with a shape's parameters, if anything: the parameter and why.
struct FilterProblem {
    std::string parameter, message;
};
std::optional<FilterProblem> filterProblem(const FilterShape& s);

// Pixels a splatting tile must carry beyond its edges so that neighbouring tiles merge
// seamlessly: a sample in the edge pixel reaches ceil(radius - 0.5) pixels outwards.
inline int filterBorder(float radius) { return std::max(0, int(std::ceil(radius - 0.5f))); }

// Each type's 1-D weight at offset x (pixels), for the renderer's splats: inline, as they
// run for every sample.
namespace filter_weight {

// Half-open so that a sample exactly between two pixels lands in one of them only.
inline float box(float x, float radius) { return (x >= -radius && x < radius) ? 1.0f : 0.0f; }

inline float tent(float x, float radius) { return std::max(0.0f, 1.0f - std::abs(x) / radius); }

// Truncated Gaussian, shifted to reach zero at the radius. The shift is the same for every
// sample: one exp per evaluation instead of two.
struct Gaussian {
    Gaussian(float radius, float stddev)
        : alpha(-1.0f / (2.0f * stddev * stddev)), shift(std::exp(alpha * radius * radius)) {}
    float operator()(float x) const { return std::max(0.0f, std::exp(alpha * x * x) - shift); }
    float alpha, shift;
};

// Mitchell-Netravali cubic over [-radius, radius].
inline float mitchell(float x, float radius, float B, float C) {
    x = std::abs(2.0f * x / radius);
    float x2 = x * x, x3 = x2 * x;
    float v;
    if (x < 1)
        v = (12 - 9 * B - 6 * C) * x3 + (-18 + 12 * B + 6 * C) * x2 + (6 - 2 * B);
    else if (x < 2)
        v = (-B - 6 * C) * x3 + (6 * B + 30 * C) * x2 + (-12 * B - 48 * C) * x + (8 * B + 24 * C);
    else
        v = 0;
    return v * (1.0f / 6.0f);
}

}  // namespace filter_weight

// The 1-D weight of a shape (a switch over its type; the renderer's filters call the
// formula of their own type directly).
float filterWeight(const FilterShape& s, float x);

// What a tile of a job rendered with the filter must look like: its region is the tile grown
// by `border` (clipped to the image), and every sample's weight lies in [weightMin,
// weightMax] (weightMin < 0 for filters with negative lobes). Splatting: the extremes of the
// separable weight w(x)·w(y) over the support. With importance: border 0, the extremes of
// FilterSampler's weights, and a pixel's Σ w gathers that weight per valid sample of a
// non-negative filter and 1 per valid sample of a filter with negative lobes.
struct FilterBounds {
    int border = 0;
    float weightMin = 0, weightMax = 0;
    bool importance = false;
};
FilterBounds filterBounds(const FilterShape& s);

}  // namespace tessera
