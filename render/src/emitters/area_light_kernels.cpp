// sampleAreaLights (area_light_table.h) over SIMD lanes. Highway compiles this file once per
// target (foreach_target.h includes it again for each); HWY_DYNAMIC_DISPATCH picks the best one
// the CPU supports on the first call.
//
// Each step is the scalar code's, operation for operation, named after it: Scene::sampleEmitter,
// DiscretePDF::sample and sampleReuse, warp::squareToUniformTriangle, Mesh::samplePosition, the
// EmitterQueryRecord constructor, AreaLight's toSolidAngle and eval. The build compiles the
// renderer with -ffp-contract=off, so that no multiply and add here (or there) is fused, and
// the lanes' results are the scalar ones bit for bit.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "emitters/area_light_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "tessera/render/emitters/area_light_table.h"

HWY_BEFORE_NAMESPACE();
namespace tessera::area_light_kernels {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
bool SampleAreaLights(const AreaLightTable&, const AreaLightLanes&) { return false; }
#else

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;
using MF = hn::Mask<DF>;

// The three coordinates of one point or direction per lane.
struct V3 {
    VF x, y, z;
};

HWY_INLINE V3 Gather3(const float* x, const float* y, const float* z, VI i) {
    const DF d;
    return {hn::GatherIndex(d, x, i), hn::GatherIndex(d, y, i), hn::GatherIndex(d, z, i)};
}

// dot(a, b) as vector.h sums it: (x + y) + z.
HWY_INLINE VF Dot(const V3& a, const V3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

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

HWY_INLINE void SampleVector(const AreaLightTable& t, const AreaLightLanes& l, size_t k) {
    const DF d;
    const DI di;
    const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
    const int32_t emitters = int32_t(t.emitterCount());

    // Scene::sampleEmitter: uniform over the emitters.
    const VF uSelect = hn::LoadU(d, l.uSelect + k);
    VI e = hn::ConvertTo(di, uSelect * hn::Set(d, float(emitters)));
    // (The floor of 0 changes no number in [0, 1); it keeps the padding lanes' garbage from
    // indexing outside the table.)
    e = hn::Max(hn::Min(e, hn::Set(di, emitters - 1)), hn::Zero(di));

    // DiscretePDF::sampleReuse over the emitter's triangles.
    const VI firstTriangle = hn::GatherIndex(di, t.firstTriangle.data(), e);
    const VI count = hn::GatherIndex(di, t.triangleCount.data(), e);
    const VI cdfBase = hn::GatherIndex(di, t.firstCdf.data(), e);
    const VF u = hn::LoadU(d, l.u0 + k);
    VI i = UpperBound(t, cdfBase, count, u) - hn::Set(di, 1);
    i = hn::Min(i, count - hn::Set(di, 1));
    const VI f = hn::GatherIndex(di, t.settled.data(), firstTriangle + i);
    const VF c0 = hn::GatherIndex(d, t.cdf.data(), cdfBase + f);
    const VF c1 = hn::GatherIndex(d, t.cdf.data(), cdfBase + f + hn::Set(di, 1));
    const VF p = c1 - c0;
    const VF reused = hn::Min(hn::Max((u - c0) / p, zero), hn::Set(d, 0x1.fffffep-1f));
    const VF uTriangle = hn::IfThenElseZero(p > zero, reused);

    // warp::squareToUniformTriangle, then the point Mesh::samplePosition makes of it.
    const VF su = hn::Sqrt(uTriangle);
    const VF bx = one - su;
    const VF by = hn::LoadU(d, l.u1 + k) * su;
    const VF b0 = one - bx - by;
    const VI tri = firstTriangle + f;
    const V3 p0 = Gather3(t.p0x.data(), t.p0y.data(), t.p0z.data(), tri);
    const V3 p1 = Gather3(t.p1x.data(), t.p1y.data(), t.p1z.data(), tri);
    const V3 p2 = Gather3(t.p2x.data(), t.p2y.data(), t.p2z.data(), tri);
    const V3 pos{p0.x * b0 + p1.x * bx + p2.x * by, p0.y * b0 + p1.y * bx + p2.y * by,
                 p0.z * b0 + p1.z * bx + p2.z * by};
    const V3 n = Gather3(t.nx.data(), t.ny.data(), t.nz.data(), tri);

    // EmitterQueryRecord(ref, p, n): distance and unit direction.
    const V3 dir{pos.x - hn::LoadU(d, l.refX + k), pos.y - hn::LoadU(d, l.refY + k),
                 pos.z - hn::LoadU(d, l.refZ + k)};
    const VF dist = hn::Sqrt(Dot(dir, dir));
    const VF inv = one / dist;
    const MF away = dist > zero;
    const V3 wi{hn::IfThenElseZero(away, dir.x * inv), hn::IfThenElseZero(away, dir.y * inv),
                hn::IfThenElse(away, dir.z * inv, one)};

    // AreaLight's toSolidAngle, then eval() / pdf.
    const VF pdfArea = hn::GatherIndex(d, t.pdfArea.data(), e);
    const VF cosL = hn::Neg(Dot(n, wi));
    VF pdf = pdfArea * dist * dist / cosL;
    pdf = hn::IfThenElseZero(hn::And(hn::And(cosL > zero, away), hn::IsFinite(pdf)), pdf);
    const VF invPdf = one / pdf;
    const VF leR = hn::GatherIndex(d, t.radianceR.data(), e) * invPdf;
    const VF leG = hn::GatherIndex(d, t.radianceG.data(), e) * invPdf;
    const VF leB = hn::GatherIndex(d, t.radianceB.data(), e) * invPdf;
    const auto hasArea = hn::GatherIndex(di, t.hasArea.data(), e) != hn::Zero(di);
    const MF carries =
        hn::And(pdf > zero, hn::Not(hn::And(hn::And(leR == zero, leG == zero), leB == zero)));
    const auto ok = hn::And(hasArea, hn::RebindMask(di, carries));

    hn::StoreU(pos.x, d, l.pX + k), hn::StoreU(pos.y, d, l.pY + k), hn::StoreU(pos.z, d, l.pZ + k);
    hn::StoreU(n.x, d, l.nX + k), hn::StoreU(n.y, d, l.nY + k), hn::StoreU(n.z, d, l.nZ + k);
    hn::StoreU(wi.x, d, l.wiX + k), hn::StoreU(wi.y, d, l.wiY + k), hn::StoreU(wi.z, d, l.wiZ + k);
    hn::StoreU(dist, d, l.dist + k), hn::StoreU(pdf, d, l.pdf + k);
    hn::StoreU(leR, d, l.leR + k), hn::StoreU(leG, d, l.leG + k), hn::StoreU(leB, d, l.leB + k);
    hn::StoreU(hn::IfThenElseZero(ok, hn::Set(di, 1)), di, l.ok + k);
}

bool SampleAreaLights(const AreaLightTable& t, const AreaLightLanes& l) {
    const size_t lanes = hn::Lanes(DF());
    for (size_t k = 0; k < l.n; k += lanes) SampleVector(t, l, k);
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
