/* Plugin `tent` (rfilter): linear falloff to zero at the radius.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 1)
 *   boolean importance  draw each sample's film position from the filter and count it in its
 *                       own pixel only, instead of splatting it (default false)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class TentFilter final : public SeparableFilter<TentFilter> {
public:
    explicit TentFilter(const PropertyList& p) : SeparableFilter(p, FilterType::Tent) {}
    float weight(float x) const { return filter_weight::tent(x, radius_); }
};

TESSERA_REGISTER_CLASS(TentFilter, "tent");

}  // namespace tessera
