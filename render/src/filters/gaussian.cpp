/* Plugin `gaussian` (rfilter): truncated Gaussian, shifted to reach zero at the radius.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 2)
 *   float stddev  standard deviation in pixels (default 0.5)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class GaussianFilter final : public ReconstructionFilter {
public:
    explicit GaussianFilter(const PropertyList& p) : ReconstructionFilter(p, 2.0f) {
        stddev_ = p.getFloat("stddev", 0.5f);
        if (!(stddev_ > 0)) p.fail("stddev", "must be positive");
        alpha_ = -1.0f / (2.0f * stddev_ * stddev_);
        // The shift is the same for every sample: one exp per evaluation instead of two
        // (splatting calls eval about 2 x (2 radius + 1) times per sample).
        shift_ = std::exp(alpha_ * radius_ * radius_);
    }
    float eval(float x) const override { return std::max(0.0f, std::exp(alpha_ * x * x) - shift_); }

private:
    float stddev_, alpha_, shift_;
};

TESSERA_REGISTER_CLASS(GaussianFilter, "gaussian");

}  // namespace tessera
