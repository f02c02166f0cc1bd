// perspectiveRays (camera_lanes.h) over SIMD lanes. Highway compiles this file once per target
// (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one the
// CPU supports on the first call. Each lane takes perspective.cpp's sampleRay steps with the
// same operations in the same order: the film mapping and the ray's length in float, the
// camera-to-world map in double as Transform::vector computes it, the normalisation in float.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "camera/perspective_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tessera/render/camera/camera_lanes.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::camera_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool PerspectiveRays(const PerspectiveRayParams&, const CameraRayLanes&) { return false; }
#else

using DD = hn::ScalableTag<double>;
using DF = hn::Rebind<float, DD>;  // as many floats as doubles
using VD = hn::Vec<DD>;
using VF = hn::Vec<DF>;
using L = CameraRayLanes;

// Transform::vector's row r: ((m[r][0] x + m[r][1] y) + m[r][2] z), rounded to float.
HWY_INLINE VF Row(const double* m, VD x, VD y, VD z) {
    const DD d;
    return hn::DemoteTo(DF(), hn::Set(d, m[0]) * x + hn::Set(d, m[1]) * y + hn::Set(d, m[2]) * z);
}

HWY_INLINE void RaysVector(const PerspectiveRayParams& p, const L& l, size_t k) {
    const DF f;
    const DD d;
    const VF one = hn::Set(f, 1.0f), two = hn::Set(f, 2.0f);
    const VF u = hn::LoadU(f, l.in[L::kFilmX] + k) * hn::Set(f, p.invWidth);
    const VF v = hn::LoadU(f, l.in[L::kFilmY] + k) * hn::Set(f, p.invHeight);
    const VF x = p.mirrored ? two * u - one : one - two * u;
    const VF cx = x * hn::Set(f, p.tanHalf);
    const VF cy = (one - two * v) * hn::Set(f, p.tanHalfY);
    // dot(dCam, dCam) as vector.h sums it, with z = 1.
    const VF len = hn::Sqrt(cx * cx + cy * cy + one * one);
    const VD dx = hn::PromoteTo(d, cx), dy = hn::PromoteTo(d, cy), dz = hn::Set(d, 1.0);
    const VF wx = Row(p.m[0], dx, dy, dz), wy = Row(p.m[1], dx, dy, dz),
             wz = Row(p.m[2], dx, dy, dz);
    // normalize: w * (1 / |w|) where |w| > 0, else w.
    const VF n = hn::Sqrt(wx * wx + wy * wy + wz * wz);
    const auto positive = n > hn::Zero(f);
    const VF s = hn::IfThenElse(positive, one / n, one);
    hn::StoreU(hn::IfThenElse(positive, wx * s, wx), f, l.out[L::kDX] + k);
    hn::StoreU(hn::IfThenElse(positive, wy * s, wy), f, l.out[L::kDY] + k);
    hn::StoreU(hn::IfThenElse(positive, wz * s, wz), f, l.out[L::kDZ] + k);
    hn::StoreU(hn::Set(f, p.nearClip) * len, f, l.out[L::kMint] + k);
    hn::StoreU(hn::Set(f, p.farClip) * len, f, l.out[L::kMaxt] + k);
    hn::StoreU(hn::Set(f, p.origin[0]), f, l.out[L::kOX] + k);
    hn::StoreU(hn::Set(f, p.origin[1]), f, l.out[L::kOY] + k);
    hn::StoreU(hn::Set(f, p.origin[2]), f, l.out[L::kOZ] + k);
}

bool PerspectiveRays(const PerspectiveRayParams& p, const L& l) {
    const size_t lanes = hn::Lanes(DD());
    for (size_t k = 0; k < l.n; k += lanes) RaysVector(p, l, k);
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::camera_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace camera_kernels {
HWY_EXPORT(PerspectiveRays);
}  // namespace camera_kernels

bool perspectiveRays(const PerspectiveRayParams& p, const CameraRayLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(camera_kernels::PerspectiveRays)(p, lanes);
}
}  // namespace tessera
#endif
