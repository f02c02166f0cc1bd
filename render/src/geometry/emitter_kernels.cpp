// mayHitLanes (emitter_triangles.h) over SIMD lanes of doubles. Highway compiles this file
// once per target (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks
// the best one the CPU supports on the first call. Each lane takes the steps of
// EmitterTriangles::mayHit with the same double operations in the same order (the renderer is
// compiled without contraction into fused multiply-adds), so every lane's answer is the
// scalar one; where the scalar test stops early, a lane goes on and its later terms are not
// read.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "geometry/emitter_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tessera/render/geometry/emitter_triangles.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::emitter_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool MayHitLanes(const EmitterTriangles&, const EmitterRayLanes&) { return false; }
#else

using DD = hn::ScalableTag<double>;
using DF = hn::Rebind<float, DD>;  // as many floats as doubles
using VD = hn::Vec<DD>;
using MD = hn::Mask<DD>;
using L = EmitterRayLanes;

struct V3 {
    VD x, y, z;
};

HWY_INLINE VD Load(const float* p, size_t k) { return hn::PromoteTo(DD(), hn::LoadU(DF(), p + k)); }
HWY_INLINE V3 Broadcast(const double* a) {
    const DD d;
    return {hn::Set(d, a[0]), hn::Set(d, a[1]), hn::Set(d, a[2])};
}
HWY_INLINE VD Dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
HWY_INLINE V3 Cross(const V3& a, const V3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
HWY_INLINE VD Norm1(const V3& a) { return hn::Abs(a.x) + hn::Abs(a.y) + hn::Abs(a.z); }

HWY_INLINE void MayHitVector(const EmitterTriangles& table, const L& l, size_t k) {
    const DD d;
    const V3 o{Load(l.in[L::kOX], k), Load(l.in[L::kOY], k), Load(l.in[L::kOZ], k)};
    const V3 dir{Load(l.in[L::kDX], k), Load(l.in[L::kDY], k), Load(l.in[L::kDZ], k)};
    const VD mint = Load(l.in[L::kMint], k), maxt = Load(l.in[L::kMaxt], k);
    const VD dn = Norm1(dir), on = Norm1(o);
    const VD slack = hn::Set(d, EmitterTriangles::kSlack);
    const VD bary = hn::Set(d, EmitterTriangles::kBarySlack);
    const VD zero = hn::Zero(d), two = hn::Set(d, 2.0);
    MD may = hn::FirstN(d, 0);
    for (const EmitterTriangles::Tri& tri : table.triangles()) {
        const V3 p0 = Broadcast(tri.p0), e1 = Broadcast(tri.e1), e2 = Broadcast(tri.e2);
        const VD edges = hn::Set(d, tri.edges);
        const V3 pv = Cross(dir, e2);
        VD det = Dot(e1, pv);
        const V3 s{o.x - p0.x, o.y - p0.y, o.z - p0.z};
        const VD reach = on + hn::Set(d, tri.reach) + Norm1(s);
        const VD mBary = slack * reach * edges * dn;
        const MD parallel = hn::Abs(det) <= mBary;
        const VD sign = hn::IfThenElse(det < zero, hn::Set(d, -1.0), hn::Set(d, 1.0));
        det = det * sign;
        const VD m = mBary + bary * det;
        const VD u = sign * Dot(s, pv);
        const V3 qv = Cross(s, e1);
        const VD v = sign * Dot(dir, qv);
        const VD t = sign * Dot(e2, qv), mT = slack * reach * edges * edges;
        MD inside = hn::And(u >= hn::Neg(m), u <= det + m);
        inside = hn::And(inside, hn::And(v >= hn::Neg(m), u + v <= det + two * m));
        inside = hn::And(inside, t >= mint * det - mT);
        inside = hn::And(inside, hn::Or(hn::Not(hn::IsFinite(maxt)), t <= maxt * det + mT));
        may = hn::Or(may, hn::Or(parallel, inside));
    }
    const VD out = hn::IfThenElseZero(may, hn::Set(d, 1.0));
    hn::StoreU(hn::DemoteTo(DF(), out), DF(), l.out[L::kMayHit] + k);
}

bool MayHitLanes(const EmitterTriangles& table, const L& l) {
    const size_t lanes = hn::Lanes(DD());
    for (size_t k = 0; k < l.n; k += lanes) MayHitVector(table, l, k);
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::emitter_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace emitter_kernels {
HWY_EXPORT(MayHitLanes);
}  // namespace emitter_kernels

bool mayHitLanes(const EmitterTriangles& t, const EmitterRayLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(emitter_kernels::MayHitLanes)(t, lanes);
}
}  // namespace tessera
#endif
