// Pixel reconstruction filter, separable: w(x, y) = eval(x) * eval(y). The math of each type
// is tessera/filter_shape.h's, which the coordinator also uses to read a scene's filter. By
// default each sample is splatted over the pixels the filter reaches (render/splat.h); with
// `importance` its film position is drawn from the filter instead (sampler(),
// tessera/filter_sampler.h).
#pragma once

#include <optional>
#include <string>

#include "tessera/filter_sampler.h"
#include "tessera/filter_shape.h"
#include "tessera/render/scene/object.h"

namespace tessera {

class ReconstructionFilter : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::ReconstructionFilter;
    ObjectType objectType() const override { return kObjectType; }
    float radius() const { return radius_; }
    // The type and parameters, for the filter's facts (filterBounds).
    const FilterShape& shape() const { return shape_; }
    virtual float eval(float x) const = 0;
    // The weights of n neighbouring pixels along one axis, w[i] = eval(float(first + i) - c):
    // the offsets of the pixel centres first, first + 1, ... from a sample at c. A splat makes
    // one such call per axis, so that the filter's formula is inlined into its loop.
    virtual void evalRow(int first, float c, int n, float* w) const = 0;
    // Pixels a tile must carry beyond its edges: filterBorder when splatting, else 0.
    int borderSize() const { return sampler_ ? 0 : filterBorder(radius_); }
    // With importance: draws film offsets from the filter; null when splatting.
    const FilterSampler* sampler() const { return sampler_ ? &*sampler_ : nullptr; }

protected:
    // Reads the parameters of type `t` (filterParameters, defaults from defaultFilterShape);
    // fails the scene where one is out of bounds (filterProblem).
    ReconstructionFilter(const PropertyList& p, FilterType t) : shape_(defaultFilterShape(t)) {
        for (const char* name : filterParameters(t)) {
            float* v = filterParameter(shape_, name);
            *v = p.getFloat(name, *v);
        }
        shape_.importance = p.getBoolean(kFilterImportance, false);
        if (auto bad = filterProblem(shape_)) p.fail(bad->parameter, bad->message);
        radius_ = shape_.radius;
        if (shape_.importance) sampler_.emplace(shape_);
    }

    FilterShape shape_;
    float radius_;
    std::optional<FilterSampler> sampler_;  // only when importance sampled
};

// A filter whose 1-D weight is Derived::weight(x) (not virtual): eval and evalRow from it.
template <class Derived>
class SeparableFilter : public ReconstructionFilter {
public:
    float eval(float x) const final { return self().weight(x); }
    void evalRow(int first, float c, int n, float* w) const final {
        for (int i = 0; i < n; ++i) w[i] = self().weight(float(first + i) - c);
    }

protected:
    using ReconstructionFilter::ReconstructionFilter;

private:
    const Derived& self() const { return static_cast<const Derived&>(*this); }
};

}  // namespace tessera
