// spawnRays (spawn_lanes.h) over SIMD lanes. Highway compiles this file once per target
// (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one the
// CPU supports on the first call. The steps are Frame::toWorld and geometry/spawn-inl.h's
// LeavingSide and OffsetRayOrigin, each the scalar code's operation for operation.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "geometry/spawn_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "geometry/spawn-inl.h"
#include "tessera/render/geometry/spawn_lanes.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::spawn_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool SpawnRays(const SpawnLanes&) { return false; }
#else

using spawn::HWY_NAMESPACE::DF;
using spawn::HWY_NAMESPACE::In3;
using spawn::HWY_NAMESPACE::Out3;
using spawn::HWY_NAMESPACE::V3;
using spawn::HWY_NAMESPACE::VF;
using S = SpawnLanes;

HWY_INLINE void SpawnVector(const S& l, size_t k) {
    const V3 s = In3(l, S::kSX, k), t = In3(l, S::kTX, k), n = In3(l, S::kNX, k);
    const V3 wo = In3(l, S::kWoX, k);
    // Frame::toWorld: s wo.x + t wo.y + n wo.z.
    const V3 d{s.x * wo.x + t.x * wo.y + n.x * wo.z, s.y * wo.x + t.y * wo.y + n.y * wo.z,
               s.z * wo.x + t.z * wo.y + n.z * wo.z};
    const V3 side =
        spawn::HWY_NAMESPACE::LeavingSide(In3(l, S::kNgX, k), In3(l, S::kBackX, k), n, d);
    const V3 o =
        spawn::HWY_NAMESPACE::OffsetRayOrigin(In3(l, S::kPX, k), In3(l, S::kErrX, k), side, side);
    Out3(l, S::kOX, o, k), Out3(l, S::kDX, d, k);
}

bool SpawnRays(const SpawnLanes& l) {
    const size_t lanes = hn::Lanes(DF());
    for (size_t k = 0; k < l.n; k += lanes) SpawnVector(l, k);
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::spawn_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace spawn_kernels {
HWY_EXPORT(SpawnRays);
}  // namespace spawn_kernels

bool spawnRays(const SpawnLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(spawn_kernels::SpawnRays)(lanes);
}
}  // namespace tessera
#endif
