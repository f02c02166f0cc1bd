// The reconstruction filters' math (filter_shape.h).
#include "tessera/filter_shape.h"

#include "tessera/filter_sampler.h"
#include "tessera/tiling.h"

namespace tessera {

namespace {
constexpr FilterType kTypes[] = {FilterType::Box, FilterType::Gaussian, FilterType::Mitchell,
                                 FilterType::Tent};
}  // namespace

const char* filterTypeName(FilterType t) {
    switch (t) {
        case FilterType::Box: return "box";
        case FilterType::Tent: return "tent";
        case FilterType::Gaussian: return "gaussian";
        case FilterType::Mitchell: return "mitchell";
    }
    return "?";
}

std::optional<FilterType> filterTypeNamed(std::string_view name) {
    for (FilterType t : kTypes)
        if (name == filterTypeName(t)) return t;
    return std::nullopt;
}

std::string filterTypeNames() {
    std::string out;
    for (FilterType t : kTypes) out += (out.empty() ? "" : ", ") + std::string(filterTypeName(t));
    return out;
}

FilterShape defaultFilterShape(FilterType t) {
    FilterShape s;
    s.type = t;
    switch (t) {
        case FilterType::Box: s.radius = 0.5f; break;  // each sample lands in one pixel
        case FilterType::Tent: s.radius = 1.0f; break;
        case FilterType::Gaussian:
        case FilterType::Mitchell: s.radius = 2.0f; break;
    }
    return s;
}

std::vector<const char*> filterParameters(FilterType t) {
    switch (t) {
        case FilterType::Gaussian: return {"radius", "stddev"};
        case FilterType::Mitchell: return {"radius", "B", "C"};
        case FilterType::Box:
        case FilterType::Tent: break;
    }
    return {"radius"};
}

float* filterParameter(FilterShape& s, std::string_view name) {
    if (name == "radius") return &s.radius;
    if (s.type == FilterType::Gaussian && name == "stddev") return &s.stddev;
    if (s.type == FilterType::Mitchell && name == "B") return &s.mitchellB;
    if (s.type == FilterType::Mitchell && name == "C") return &s.mitchellC;
    return nullptr;
}

std::optional<FilterProblem> filterProblem(const FilterShape& s) {
    if (!(s.radius > 0 && s.radius <= float(kMaxFilterRadius)))
        return FilterProblem{"radius",
                             "must lie in (0, " + std::to_string(kMaxFilterRadius) + "] pixels"};
    if (s.type == FilterType::Gaussian && !(s.stddev > 0))
        return FilterProblem{"stddev", "must be positive"};
    return std::nullopt;
}

float filterWeight(const FilterShape& s, float x) {
    switch (s.type) {
        case FilterType::Box: return filter_weight::box(x, s.radius);
        case FilterType::Tent: return filter_weight::tent(x, s.radius);
        case FilterType::Gaussian: return filter_weight::Gaussian(s.radius, s.stddev)(x);
        case FilterType::Mitchell:
            return filter_weight::mitchell(x, s.radius, s.mitchellB, s.mitchellC);
    }
    return 0;
}

FilterBounds filterBounds(const FilterShape& s) {
    if (s.importance) {
        // A sample's weight is the product of two 1-D weights (one per axis).
        const FilterSampler f(s);
        const float lo = f.minWeight(), hi = f.maxWeight();
        FilterBounds out;
        out.importance = true;
        out.weightMin = lo < 0 ? lo * hi : lo * lo;
        out.weightMax = std::max(hi * hi, lo * lo);
        return out;
    }
    // The 1-D extremes over the support, sampled finely, and the centre (the peak of every
    // type here); the 2-D weight's extremes are products of two of them.
    float lo = 0, hi = 0;
    const float r = s.radius;
    constexpr int kSteps = 4096;
    for (int i = 0; i <= kSteps; ++i) {
        float v = filterWeight(s, -r + 2 * r * float(i) / kSteps);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    hi = std::max(hi, filterWeight(s, 0));
    FilterBounds out;
    out.border = filterBorder(r);
    out.weightMin = std::min(0.0f, lo * hi);
    out.weightMax = std::max(hi * hi, lo * lo);
    return out;
}

}  // namespace tessera
