/* Plugin `box` (rfilter): constant weight inside the radius.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 0.5: each sample lands in one pixel)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class BoxFilter final : public ReconstructionFilter {
public:
    explicit BoxFilter(const PropertyList& p) : ReconstructionFilter(p, 0.5f) {}
    // Half-open so that a sample exactly between two pixels lands in one of them only.
    float eval(float x) const override { return (x >= -radius_ && x < radius_) ? 1.0f : 0.0f; }
};

TESSERA_REGISTER_CLASS(BoxFilter, "box");

}  // namespace tessera
