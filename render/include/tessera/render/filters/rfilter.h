// Pixel reconstruction filter, separable: w(x, y) = eval(x) * eval(y). The math of each type
// is tessera/filter_shape.h's, which the coordinator also uses to read a scene's filter.
#pragma once

#include <string>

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
    // Pixels a tile must carry beyond its edges (filterBorder).
    int borderSize() const { return filterBorder(radius_); }

protected:
    // Reads the parameters of type `t` (filterParameters, defaults from defaultFilterShape);
    // fails the scene where one is out of bounds (filterProblem).
    ReconstructionFilter(const PropertyList& p, FilterType t) : shape_(defaultFilterShape(t)) {
        for (const char* name : filterParameters(t)) {
            float* v = filterParameter(shape_, name);
            *v = p.getFloat(name, *v);
        }
        if (auto bad = filterProblem(shape_)) p.fail(bad->parameter, bad->message);
        radius_ = shape_.radius;
    }

    FilterShape shape_;
    float radius_;
};

}  // namespace tessera
