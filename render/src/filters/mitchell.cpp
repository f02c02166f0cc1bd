/* Plugin `mitchell` (rfilter): Mitchell-Netravali cubic.
 *
 * Parameters:
 *   float radius  support radius in pixels (default 2)
 *   float B, C    the cubic's parameters (default 1/3 each)
 */
#include "tessera/render/filters/rfilter.h"

namespace tessera {

class MitchellFilter final : public ReconstructionFilter {
public:
    explicit MitchellFilter(const PropertyList& p) : ReconstructionFilter(p, 2.0f) {
        B_ = p.getFloat("B", 1.0f / 3.0f);
        C_ = p.getFloat("C", 1.0f / 3.0f);
    }
    float eval(float x) const override {
        x = std::abs(2.0f * x / radius_);
        float x2 = x * x, x3 = x2 * x;
        float v;
        if (x < 1)
            v = (12 - 9 * B_ - 6 * C_) * x3 + (-18 + 12 * B_ + 6 * C_) * x2 + (6 - 2 * B_);
        else if (x < 2)
            v = (-B_ - 6 * C_) * x3 + (6 * B_ + 30 * C_) * x2 + (-12 * B_ - 48 * C_) * x +
                (8 * B_ + 24 * C_);
        else
            v = 0;
        return v * (1.0f / 6.0f);
    }

private:
    float B_, C_;
};

TESSERA_REGISTER_CLASS(MitchellFilter, "mitchell");

}  // namespace tessera
