/* Plugin `box` (rfilter): constant weight inside the radius.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 0.5: each sample lands in one pixel)
 *   boolean importance  draw each sample's film position from the filter and count it in its
 *                       own pixel only, instead of splatting it (default false)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class BoxFilter final : public SeparableFilter<BoxFilter> {
public:
    explicit BoxFilter(const PropertyList& p) : SeparableFilter(p, FilterType::Box) {}
    float weight(float x) const { return filter_weight::box(x, radius_); }
};

TESSERA_REGISTER_CLASS(BoxFilter, "box");

}  // namespace tessera
