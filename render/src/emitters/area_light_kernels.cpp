// sampleAreaLights (area_light_table.h) over SIMD lanes. Highway compiles this file once per
// target (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one
// the CPU supports on the first call.
//
// Each step is the scalar code's, operation for operation, named after it: Scene::sampleEmitter,
// DiscretePDF::sample and sampleReuse, warp::squareToUniformTriangle, Mesh::samplePosition, the
// EmitterQueryRecord constructor, AreaLight's toSolidAngle and eval, Frame::toLocal and
// lighting.h's shadowRay (geometry/spawn-inl.h). The build compiles the
// renderer with -ffp-contract=off, so that no multiply and add here (or there) is fused, and
// the lanes' results are the scalar ones bit for bit.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "emitters/area_light_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "geometry/spawn-inl.h"
#include "tessera/render/emitters/area_light_table.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::area_light_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool SampleAreaLights(const AreaLightTable&, const AreaLightLanes&) { return false; }
#else

using spawn::HWY_NAMESPACE::DF;
using spawn::HWY_NAMESPACE::DI;
using spawn::HWY_NAMESPACE::Dot;
using spawn::HWY_NAMESPACE::In3;
using spawn::HWY_NAMESPACE::MF;
using spawn::HWY_NAMESPACE::Out3;
using spawn::HWY_NAMESPACE::V3;
using spawn::HWY_NAMESPACE::VF;
using VI = hn::Vec<DI>;
using L = AreaLightLanes;

HWY_INLINE V3 Gather3(const std::vector<float>& x, const std::vector<float>& y,
                      const std::vector<float>& z, VI i) {
    const DF d;
    return {hn::GatherIndex(d, x.data(), i), hn::GatherIndex(d, y.data(), i),
            hn::GatherIndex(d, z.data(), i)};
}

// Entry e of a per-emitter array. With one emitter every lane's e is 0 (PickTriangle clamps
// it), so the entry is a broadcast rather than a gather.
template <bool kOne, class D, class T>
HWY_INLINE hn::Vec<D> OfEmitter(D d, const std::vector<T>& a, VI e) {
    if constexpr (kOne) {
        (void)e;
        return hn::Set(d, a[0]);
    } else {
        return hn::GatherIndex(d, a.data(), e);
    }
}

// DiscretePDF::sample's std::upper_bound over entries 1..count of each lane's CDF (from
// `cdfBase`) for u: the first entry above u, relative to the base (count + 1 if none).
HWY_INLINE VI UpperBound(const AreaLightTable& t, VI cdfBase, VI count, VF u) {
    const DF d;
    const DI di;
    VI first = hn::Set(di, 1);
    for (int32_t left = t.maxTriangles; left > 0; left >>= 1) {
        const auto active = count > hn::Zero(di);
        const VI step = hn::ShiftRight<1>(count);
        const VI it = first + step;
        const VF value =
            hn::GatherIndex(d, t.cdf.data(), hn::IfThenElse(active, cdfBase + it, cdfBase));
        const auto advance = hn::And(active, hn::RebindMask(di, hn::Not(u < value)));
        first = hn::IfThenElse(advance, it + hn::Set(di, 1), first);
        count = hn::IfThenElse(advance, count - step - hn::Set(di, 1),
                               hn::IfThenElse(active, step, count));
    }
    return first;
}

// Scene::sampleEmitter, then DiscretePDF::sampleReuse over the emitter's triangles: the
// emitter, the triangle (an index into the triangle arrays) and the reused number.
template <bool kOne>
HWY_INLINE void PickTriangle(const AreaLightTable& t, VF uSelect, VF u, VI& e, VI& tri,
                             VF& uTriangle) {
    const DF d;
    const DI di;
    const int32_t emitters = int32_t(t.emitterCount());
    e = hn::ConvertTo(di, uSelect * hn::Set(d, float(emitters)));
    // (The floor of 0 changes no number in [0, 1); it keeps the padding lanes' garbage from
    // indexing outside the table.)
    e = hn::Max(hn::Min(e, hn::Set(di, emitters - 1)), hn::Zero(di));
    const VI firstTriangle = OfEmitter<kOne>(di, t.firstTriangle, e);
    const VI count = OfEmitter<kOne>(di, t.triangleCount, e);
    const VI cdfBase = OfEmitter<kOne>(di, t.firstCdf, e);
    VI i = UpperBound(t, cdfBase, count, u) - hn::Set(di, 1);
    i = hn::Min(i, count - hn::Set(di, 1));
    const VI f = hn::GatherIndex(di, t.settled.data(), firstTriangle + i);
    const VF c0 = hn::GatherIndex(d, t.cdf.data(), cdfBase + f);
    const VF c1 = hn::GatherIndex(d, t.cdf.data(), cdfBase + f + hn::Set(di, 1));
    const VF p = c1 - c0;
    const VF zero = hn::Zero(d);
    const VF reused = hn::Min(hn::Max((u - c0) / p, zero), hn::Set(d, 0x1.fffffep-1f));
    uTriangle = hn::IfThenElseZero(p > zero, reused);
    tri = firstTriangle + f;
}

template <bool kOne>
HWY_INLINE void SampleVector(const AreaLightTable& t, const L& l, size_t k) {
    const DF d;
    const DI di;
    const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
    VI e, tri;
    VF uTriangle;
    PickTriangle<kOne>(t, hn::LoadU(d, l.in[L::kUSelect] + k), hn::LoadU(d, l.in[L::kU0] + k), e,
                       tri, uTriangle);

    // warp::squareToUniformTriangle, then the point Mesh::samplePosition makes of it.
    const VF su = hn::Sqrt(uTriangle);
    const VF bx = one - su;
    const VF by = hn::LoadU(d, l.in[L::kU1] + k) * su;
    const VF b0 = one - bx - by;
    const V3 p0 = Gather3(t.p0x, t.p0y, t.p0z, tri);
    const V3 p1 = Gather3(t.p1x, t.p1y, t.p1z, tri);
    const V3 p2 = Gather3(t.p2x, t.p2y, t.p2z, tri);
    const V3 pos{p0.x * b0 + p1.x * bx + p2.x * by, p0.y * b0 + p1.y * bx + p2.y * by,
                 p0.z * b0 + p1.z * bx + p2.z * by};
    const V3 n = Gather3(t.nx, t.ny, t.nz, tri);

    // EmitterQueryRecord(ref, p, n): distance and unit direction.
    const V3 ref = In3(l, L::kPX, k);
    const V3 dir{pos.x - ref.x, pos.y - ref.y, pos.z - ref.z};
    const VF dist = hn::Sqrt(Dot(dir, dir));
    const VF inv = one / dist;
    const MF away = dist > zero;
    const V3 wi{hn::IfThenElseZero(away, dir.x * inv), hn::IfThenElseZero(away, dir.y * inv),
                hn::IfThenElse(away, dir.z * inv, one)};

    // AreaLight's toSolidAngle, then eval() / pdf.
    const VF cosL = hn::Neg(Dot(n, wi));
    VF pdf = OfEmitter<kOne>(d, t.pdfArea, e) * dist * dist / cosL;
    pdf = hn::IfThenElseZero(hn::And(hn::And(cosL > zero, away), hn::IsFinite(pdf)), pdf);
    const VF invPdf = one / pdf;
    const VF leR = OfEmitter<kOne>(d, t.radianceR, e) * invPdf;
    const VF leG = OfEmitter<kOne>(d, t.radianceG, e) * invPdf;
    const VF leB = OfEmitter<kOne>(d, t.radianceB, e) * invPdf;
    const auto hasArea = OfEmitter<kOne>(di, t.hasArea, e) != hn::Zero(di);
    const MF carries =
        hn::And(pdf > zero, hn::Not(hn::And(hn::And(leR == zero, leG == zero), leB == zero)));
    const auto ok = hn::And(hasArea, hn::RebindMask(di, carries));

    // The BSDF query's wo (Frame::toLocal) and the shadow segment (lighting.h's shadowRay).
    const V3 s = In3(l, L::kSX, k), tv = In3(l, L::kTX, k), sn = In3(l, L::kNX, k);
    const V3 wo{Dot(wi, s), Dot(wi, tv), Dot(wi, sn)};
    V3 origin, shadowDir;
    VF maxt;
    spawn::HWY_NAMESPACE::SpawnRayTo(ref, In3(l, L::kErrX, k), In3(l, L::kNgX, k),
                                     In3(l, L::kBackX, k), sn, pos, n, origin, shadowDir, maxt);

    Out3(l, L::kLightPX, pos, k), Out3(l, L::kLightNX, n, k), Out3(l, L::kWiX, wi, k);
    hn::StoreU(dist, d, l.out[L::kDist] + k), hn::StoreU(pdf, d, l.out[L::kPdf] + k);
    hn::StoreU(leR, d, l.out[L::kLeR] + k), hn::StoreU(leG, d, l.out[L::kLeG] + k);
    hn::StoreU(leB, d, l.out[L::kLeB] + k);
    Out3(l, L::kWoX, wo, k), Out3(l, L::kOriginX, origin, k), Out3(l, L::kDirX, shadowDir, k);
    hn::StoreU(maxt, d, l.out[L::kMaxt] + k);
    hn::StoreU(hn::IfThenElseZero(ok, hn::Set(di, 1)), di, l.ok + k);
}

bool SampleAreaLights(const AreaLightTable& t, const AreaLightLanes& l) {
    const size_t lanes = hn::Lanes(DF());
    if (t.emitterCount() == 1) {
        for (size_t k = 0; k < l.n; k += lanes) SampleVector<true>(t, l, k);
    } else {
        for (size_t k = 0; k < l.n; k += lanes) SampleVector<false>(t, l, k);
    }
    return true;
}
#endif

}  // namespace HWY_NAMESPACE
}  // namespace tessera::area_light_kernels
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace tessera {
namespace area_light_kernels {
HWY_EXPORT(SampleAreaLights);
}  // namespace area_light_kernels

bool sampleAreaLights(const AreaLightTable& t, const AreaLightLanes& lanes) {
    if (lanes.n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(area_light_kernels::SampleAreaLights)(t, lanes);
}
}  // namespace tessera
#endif
