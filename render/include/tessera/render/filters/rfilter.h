// Pixel reconstruction filter, separable: w(x, y) = eval(x) * eval(y).
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include "tessera/render/scene/object.h"
#include "tessera/tiling.h"

namespace tessera {

class ReconstructionFilter : public Object {
public:
    static constexpr ObjectType kObjectType = ObjectType::ReconstructionFilter;
    ObjectType objectType() const override { return kObjectType; }
    float radius() const { return radius_; }
    virtual float eval(float x) const = 0;
    // Pixels a tile must carry beyond its edges so that neighbouring tiles merge seamlessly:
    // a sample in the edge pixel reaches ceil(radius - 0.5) pixels outwards.
    int borderSize() const { return std::max(0, int(std::ceil(radius_ - 0.5f))); }

protected:
    // Reads `radius` (default `defaultRadius`); fails the scene outside (0, kMaxFilterRadius].
    ReconstructionFilter(const PropertyList& p, float defaultRadius)
        : radius_(p.getFloat("radius", defaultRadius)) {
        if (!(radius_ > 0 && radius_ <= float(kMaxFilterRadius)))
            p.fail("radius", "must lie in (0, " + std::to_string(kMaxFilterRadius) + "] pixels");
    }

    float radius_;
};

}  // namespace tessera
