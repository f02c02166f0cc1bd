/* Plugin `gaussian` (rfilter): truncated Gaussian, shifted to reach zero at the radius.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 2)
 *   float stddev  standard deviation in pixels (default 0.5)
 *   boolean importance  draw each sample's film position from the filter and count it in its
 *                       own pixel only, instead of splatting it (default false)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class GaussianFilter final : public SeparableFilter<GaussianFilter> {
public:
    explicit GaussianFilter(const PropertyList& p)
        : SeparableFilter(p, FilterType::Gaussian), weight_(radius_, shape_.stddev) {}
    float weight(float x) const { return weight_(x); }

private:
    filter_weight::Gaussian weight_;
};

TESSERA_REGISTER_CLASS(GaussianFilter, "gaussian");

}  // namespace tessera
