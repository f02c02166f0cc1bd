// Per-lane 3-vectors and ray spawning over SIMD lanes, for the Highway kernels: V3 and its
// loads from the lanes structs' arrays, and geometry/intersection.h's leavingSide,
// offsetRayOrigin, stepAway and segment, operation for operation (the same float operations in
// the same order, so each lane's result is the scalar one bit for bit; the renderer is compiled
// without contraction into fused multiply-adds). Included once per target by a kernel file
// after hwy/foreach_target.h (Highway's per-target include guard below).
#if defined(TESSERA_RENDER_SPAWN_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef TESSERA_RENDER_SPAWN_INL_H_
#undef TESSERA_RENDER_SPAWN_INL_H_
#else
#define TESSERA_RENDER_SPAWN_INL_H_
#endif

#include <hwy/highway.h>

#include "tessera/render/geometry/intersection.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::spawn {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using MF = hn::Mask<DF>;

// The three coordinates of one point or direction per lane.
struct V3 {
    VF x, y, z;
};

HWY_INLINE V3 Load3(const float* x, const float* y, const float* z, size_t k) {
    const DF d;
    return {hn::LoadU(d, x + k), hn::LoadU(d, y + k), hn::LoadU(d, z + k)};
}
HWY_INLINE void Store3(const V3& v, float* x, float* y, float* z, size_t k) {
    const DF d;
    hn::StoreU(v.x, d, x + k), hn::StoreU(v.y, d, y + k), hn::StoreU(v.z, d, z + k);
}
// Quantity x (its three coordinates are x, x + 1, x + 2) of a lanes struct's inputs or
// outputs (AreaLightLanes, HitLanes, SpawnLanes), at lanes k onwards.
template <class Lanes>
HWY_INLINE V3 In3(const Lanes& l, typename Lanes::In x, size_t k) {
    return Load3(l.in[x], l.in[x + 1], l.in[x + 2], k);
}
template <class Lanes>
HWY_INLINE void Out3(const Lanes& l, typename Lanes::Out x, const V3& v, size_t k) {
    Store3(v, l.out[x], l.out[x + 1], l.out[x + 2], k);
}
HWY_INLINE V3 operator-(const V3& a, const V3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
HWY_INLINE V3 Scale(const V3& a, VF s) { return {a.x * s, a.y * s, a.z * s}; }
HWY_INLINE V3 Neg3(const V3& a) { return {hn::Neg(a.x), hn::Neg(a.y), hn::Neg(a.z)}; }
HWY_INLINE V3 Abs3(const V3& a) { return {hn::Abs(a.x), hn::Abs(a.y), hn::Abs(a.z)}; }
HWY_INLINE V3 Select3(MF m, const V3& a, const V3& b) {
    return {hn::IfThenElse(m, a.x, b.x), hn::IfThenElse(m, a.y, b.y), hn::IfThenElse(m, a.z, b.z)};
}
// dot(a, b) as vector.h sums it: (x + y) + z.
HWY_INLINE VF Dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// detail::stepAway: one ULP away from c in the direction of o's sign.
HWY_INLINE VF StepAway(VF c, VF o) {
    const DF d;
    const DI di;
    const VF zero = hn::Zero(d);
    const auto same = hn::RebindMask(di, hn::Not(hn::Xor(c > zero, o > zero)));
    const auto bits = hn::BitCast(di, c) + hn::IfThenElse(same, hn::Set(di, 1), hn::Set(di, -1));
    VF r = hn::BitCast(d, bits);
    r = hn::IfThenElse(c == zero,
                       hn::IfThenElse(o > zero, hn::Set(d, 0x1p-149f), hn::Set(d, -0x1p-149f)), r);
    return hn::IfThenElse(hn::Or(o == zero, hn::Not(hn::IsFinite(c))), c, r);
}

// offsetRayOrigin(p, pError, n, w).
HWY_INLINE V3 OffsetRayOrigin(const V3& p, const V3& pError, const V3& n, const V3& w) {
    const DF d;
    const VF dist = Dot(Abs3(n), pError) * hn::Set(d, tessera::detail::kErrorScale);
    V3 offset = Scale(n, dist);
    offset = Select3(Dot(w, n) < hn::Zero(d), Neg3(offset), offset);
    const V3 po{p.x + offset.x, p.y + offset.y, p.z + offset.z};
    return {StepAway(po.x, offset.x), StepAway(po.y, offset.y), StepAway(po.z, offset.z)};
}

// detail::leavingSide(its, d): the normal of the side a ray towards dir leaves from.
HWY_INLINE V3 LeavingSide(const V3& ng, const V3& wi, const V3& sn, const V3& dir) {
    const DF d;
    const VF zero = hn::Zero(d);
    const VF gd = Dot(ng, dir), gi = Dot(ng, wi), si = Dot(sn, wi), sd = Dot(sn, dir);
    const VF gg = gi * gd, ss = si * sd;
    const MF disagree = hn::And(hn::And(gg != zero, ss != zero), hn::Xor(gg > zero, ss > zero));
    // Disagreeing: the incoming side (ng where gi > 0), flipped unless si * sd > 0.
    const MF keepDisagree = hn::Not(hn::Xor(gi > zero, ss > zero));
    const MF keep = hn::Or(hn::And(disagree, keepDisagree), hn::AndNot(disagree, gd >= zero));
    return Select3(keep, ng, Neg3(ng));
}

// The shadow segment of spawnRayTo(its, target, &targetNormal): its origin, unit direction
// and maxt (Ray3f's mint is 0).
HWY_INLINE void SpawnRayTo(const V3& p, const V3& pError, const V3& ng, const V3& wi, const V3& sn,
                           const V3& target, const V3& targetNormal, V3& origin, V3& dir,
                           VF& maxt) {
    const DF d;
    const V3 n = LeavingSide(ng, wi, sn, target - p);
    origin = OffsetRayOrigin(p, pError, n, n);
    // detail::segment, with detail::magnitudeError(target).
    const V3 targetError = Scale(Abs3(target), hn::Set(d, floatGamma(7)));
    const V3 t = OffsetRayOrigin(target, targetError, targetNormal, origin - target);
    const V3 dd = t - origin;
    const VF len = hn::Sqrt(Dot(dd, dd));
    const MF usable = hn::And(len > hn::Zero(d), hn::IsFinite(len));
    const V3 unit = Scale(dd, hn::Set(d, 1.0f) / len);
    dir = {hn::IfThenElseZero(usable, unit.x), hn::IfThenElseZero(usable, unit.y),
           hn::IfThenElse(usable, unit.z, hn::Set(d, 1.0f))};
    maxt = hn::IfThenElseZero(usable, len * hn::Set(d, 1.0f - 1e-5f));
}

}  // namespace HWY_NAMESPACE
}  // namespace tessera::spawn
HWY_AFTER_NAMESPACE();

#endif  // per-target include guard
