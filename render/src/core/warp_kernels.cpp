// cosineHemisphereLanes (warp_lanes.h) over SIMD lanes. Highway compiles this file once per
// target (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one
// the CPU supports on the first call. Each lane takes warp.cpp's steps: the concentric disk
// mapping with its sine and cosine polynomials, then z = safeSqrt(1 − x² − y²).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "core/warp_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tessera/render/core/vector.h"
#include "tessera/render/core/warp_lanes.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::warp_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool CosineHemisphere(const CosineHemisphereLanes&) { return false; }
#else

using DF = hn::ScalableTag<float>;
using VF = hn::Vec<DF>;
using L = CosineHemisphereLanes;

// warp.cpp's sinQuarter and cosQuarter.
HWY_INLINE VF SinQuarter(VF x) {
    const DF f;
    const VF x2 = x * x;
    return x + x * x2 *
                   (hn::Set(f, -1.0f / 6) +
                    x2 * (hn::Set(f, 1.0f / 120) +
                          x2 * (hn::Set(f, -1.0f / 5040) + x2 * hn::Set(f, 1.0f / 362880))));
}
HWY_INLINE VF CosQuarter(VF x) {
    const DF f;
    const VF x2 = x * x;
    return hn::Set(f, 1.0f) +
           x2 * (hn::Set(f, -0.5f) +
                 x2 * (hn::Set(f, 1.0f / 24) +
                       x2 * (hn::Set(f, -1.0f / 720) +
                             x2 * (hn::Set(f, 1.0f / 40320) + x2 * hn::Set(f, -1.0f / 3628800)))));
}

HWY_INLINE void HemisphereVector(const L& l, size_t k) {
    const DF f;
    const VF one = hn::Set(f, 1.0f), two = hn::Set(f, 2.0f), zero = hn::Zero(f);
    const VF a = two * hn::LoadU(f, l.in[L::kU0] + k) - one;
    const VF b = two * hn::LoadU(f, l.in[L::kU1] + k) - one;
    // squareToUniformDisk: the centre maps to itself (and would divide 0 by 0).
    const auto centre = hn::And(hn::Eq(a, zero), hn::Eq(b, zero));
    const auto wide = hn::Gt(hn::Abs(a), hn::Abs(b));
    const VF r = hn::IfThenElse(wide, a, b), other = hn::IfThenElse(wide, b, a);
    const VF t = hn::Set(f, kPi / 4) * (other / hn::IfThenElse(centre, one, r));
    const VF c = CosQuarter(t), s = SinQuarter(t);
    const VF x = hn::IfThenZeroElse(centre, r * hn::IfThenElse(wide, c, s));
    const VF y = hn::IfThenZeroElse(centre, r * hn::IfThenElse(wide, s, c));
    hn::StoreU(x, f, l.out[L::kX] + k);
    hn::StoreU(y, f, l.out[L::kY] + k);
    hn::StoreU(hn::Sqrt(hn::Max(one - x * x - y * y, zero)), f, l.out[L::kZ] + k);
}

bool CosineHemisphere(const L& l) {
    const size_t lanes = hn::Lanes(DF());
    for (size_t k = 0; k < l.n; k += lanes) HemisphereVector(l, k);
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::warp_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace warp_kernels {
HWY_EXPORT(CosineHemisphere);
}  // namespace warp_kernels

bool cosineHemisphereLanes(const CosineHemisphereLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(warp_kernels::CosineHemisphere)(lanes);
}

}  // namespace tessera
#endif
