/* Plugin `mitchell` (rfilter): Mitchell-Netravali cubic.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 2)
 *   float B, C    the cubic's parameters (default 1/3 each)
 *   boolean importance  draw each sample's film position from the filter and count it in its
 *                       own pixel only, instead of splatting it (default false)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class MitchellFilter final : public SeparableFilter<MitchellFilter> {
public:
    explicit MitchellFilter(const PropertyList& p) : SeparableFilter(p, FilterType::Mitchell) {}
    float weight(float x) const {
        return filter_weight::mitchell(x, radius_, shape_.mitchellB, shape_.mitchellC);
    }
};

TESSERA_REGISTER_CLASS(MitchellFilter, "mitchell");

}  // namespace tessera
