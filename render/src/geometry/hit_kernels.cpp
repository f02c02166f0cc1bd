// fillHits (hit_lanes.h) over SIMD lanes. Highway compiles this file once per target
// (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one the
// CPU supports on the first call.
//
// Each step is Accel::fill's (geometry/accel.cpp), operation for operation: the barycentric
// point, its error bound (barycentricError and the edge floor), the geometric normal, the
// interpolated shading normal with its validity and blocked-ray tests, viewConsistentNormal,
// and Frame's coordinateSystem. The renderer is compiled with -ffp-contract=off, so that no
// multiply and add is fused here or there, and the lanes' results are the scalar ones bit for
// bit.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "geometry/hit_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "geometry/spawn-inl.h"
#include "tessera/render/geometry/hit_lanes.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::hit_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool FillHits(const HitLanes&) { return false; }
#else

using spawn::HWY_NAMESPACE::Abs3;
using spawn::HWY_NAMESPACE::DF;
using spawn::HWY_NAMESPACE::Dot;
using spawn::HWY_NAMESPACE::In3;
using spawn::HWY_NAMESPACE::MF;
using spawn::HWY_NAMESPACE::Neg3;
using spawn::HWY_NAMESPACE::Out3;
using spawn::HWY_NAMESPACE::Scale;
using spawn::HWY_NAMESPACE::Select3;
using spawn::HWY_NAMESPACE::V3;
using spawn::HWY_NAMESPACE::VF;
using spawn::HWY_NAMESPACE::operator-;
using H = HitLanes;

HWY_INLINE V3 Add3(const V3& a, const V3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
HWY_INLINE V3 Cross(const V3& a, const V3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
// vector.h's normalize: v / |v| where |v| > 0 (as v * (1 / |v|)), else v.
HWY_INLINE V3 Normalize(const V3& v) {
    const DF d;
    const VF n = hn::Sqrt(Dot(v, v));
    return Select3(n > hn::Zero(d), Scale(v, hn::Set(d, 1.0f) / n), v);
}
HWY_INLINE MF IsFinite3(const V3& v) {
    return hn::And(hn::And(hn::IsFinite(v.x), hn::IsFinite(v.y)), hn::IsFinite(v.z));
}
// Barycentric combination b0 a + b1 b + b2 c.
HWY_INLINE V3 Combine(const V3& a, const V3& b, const V3& c, VF b0, VF b1, VF b2) {
    return Add3(Add3(Scale(a, b0), Scale(b, b1)), Scale(c, b2));
}

// accel.cpp's viewConsistentNormal(ns, ng, wi).
HWY_INLINE V3 ViewConsistentNormal(const V3& ns, const V3& ng, const V3& wi) {
    const DF d;
    const VF zero = hn::Zero(d);
    const V3 g = Select3(Dot(ng, ns) < zero, Neg3(ng), ng);
    const VF s = Dot(ns, wi), c = Dot(g, wi);
    const MF keep = hn::Or(c == zero, s * c > zero);
    const VF t = (hn::Set(d, 0.01f) * c - s) / c;
    const V3 b = Normalize(Add3(ns, Scale(g, t)));
    return Select3(keep, ns, Select3(IsFinite3(b), b, g));
}

// Frame(n)'s coordinateSystem (Duff et al.).
HWY_INLINE void CoordinateSystem(const V3& n, V3& s, V3& t) {
    const DF d;
    const VF one = hn::Set(d, 1.0f);
    const VF sign = hn::CopySign(one, n.z);
    const VF a = hn::Set(d, -1.0f) / (sign + n.z);
    const VF b = n.x * n.y * a;
    const VF negSign = hn::Neg(sign);
    s = {one + sign * n.x * n.x * a, sign * b, negSign * n.x};
    t = {b, sign + n.y * n.y * a, hn::Neg(n.y)};
}

HWY_INLINE void FillVector(const H& l, size_t k) {
    const DF d;
    const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
    const VF b1 = hn::LoadU(d, l.in[H::kU] + k), b2 = hn::LoadU(d, l.in[H::kV] + k);
    const VF b0 = one - b1 - b2;
    const V3 p0 = In3(l, H::kP0X, k), p1 = In3(l, H::kP1X, k), p2 = In3(l, H::kP2X, k);

    const V3 p = Combine(p0, p1, p2, b0, b1, b2);
    const V3 ng = Normalize(Cross(p1 - p0, p2 - p0));
    const V3 e10 = p1 - p0, e20 = p2 - p0, e21 = p2 - p1;
    const VF edge = hn::Sqrt(hn::Max(hn::Max(Dot(e10, e10), Dot(e20, e20)), Dot(e21, e21)));
    // barycentricError, then the floor of a few ULPs of the longest edge along the normal.
    const V3 bary = Scale(Add3(Add3(Abs3(Scale(p0, b0)), Abs3(Scale(p1, b1))), Abs3(Scale(p2, b2))),
                          hn::Set(d, floatGamma(7)));
    const V3 pError = Add3(bary, Scale(Abs3(ng), hn::Set(d, floatGamma(3)) * edge));

    // The shading normal, where the mesh has vertex normals.
    const V3 wi = Neg3(In3(l, H::kDX, k));
    const V3 n =
        Normalize(Combine(In3(l, H::kN0X, k), In3(l, H::kN1X, k), In3(l, H::kN2X, k), b0, b1, b2));
    const MF valid = hn::And(IsFinite3(n), Dot(n, n) > hn::Set(d, 0.5f));
    const VF bound = hn::Set(d, 4.0f) *
                     (Dot(Abs3(ng), pError) + hn::Set(d, floatGamma(1)) * hn::Sqrt(Dot(p, p)));
    const MF blockedRay = hn::Abs(Dot(ng, In3(l, H::kOX, k) - p)) <= bound;
    V3 frameN = Select3(blockedRay, n, ViewConsistentNormal(n, ng, wi));
    frameN = Select3(valid, frameN, ng);
    frameN = Select3(hn::LoadU(d, l.in[H::kHasNormals] + k) > zero, frameN, ng);
    V3 s, t;
    CoordinateSystem(frameN, s, t);

    Out3(l, H::kPX, p, k), Out3(l, H::kErrX, pError, k), Out3(l, H::kNgX, ng, k);
    Out3(l, H::kSX, s, k), Out3(l, H::kTX, t, k), Out3(l, H::kNX, frameN, k);
}

bool FillHits(const HitLanes& l) {
    const size_t lanes = hn::Lanes(DF());
    for (size_t k = 0; k < l.n; k += lanes) FillVector(l, k);
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::hit_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace hit_kernels {
HWY_EXPORT(FillHits);
}  // namespace hit_kernels

bool fillHits(const HitLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(hit_kernels::FillHits)(lanes);
}
}  // namespace tessera
#endif
