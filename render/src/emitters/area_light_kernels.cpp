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

#include <algorithm>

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

// Entries of the lights' tables: gathers, or where every table fits in one vector (kSmall: a
// light of a few triangles), permutations of the table's vector, copied once per call, which
// are far cheaper. Both give the entries themselves.
template <bool kSmall>
struct Fetch {
    enum Table : uint8_t {
        kP0X,
        kP0Y,
        kP0Z,
        kP1X,
        kP1Y,
        kP1Z,
        kP2X,
        kP2Y,
        kP2Z,
        kNX,
        kNY,
        kNZ,
        kCdf,
        kTables
    };
    static constexpr size_t kMax = hn::MaxLanes(DF());

    const AreaLightTable& t;
    const std::vector<float>* arrays[kTables];
    HWY_ALIGN float small[kSmall ? kTables : 1][kMax] = {};
    HWY_ALIGN int32_t settled[kMax] = {};

    explicit Fetch(const AreaLightTable& table)
        : t(table), arrays{&t.p0x, &t.p0y, &t.p0z, &t.p1x, &t.p1y, &t.p1z, &t.p2x,
                           &t.p2y, &t.p2z, &t.nx,  &t.ny,  &t.nz,  &t.cdf} {
        if constexpr (kSmall) {
            for (int q = 0; q < kTables; ++q)
                std::copy(arrays[q]->begin(), arrays[q]->end(), small[q]);
            std::copy(t.settled.begin(), t.settled.end(), settled);
        }
    }
    HWY_INLINE VF operator()(Table q, VI i) const {
        const DF d;
        if constexpr (kSmall)
            return hn::TableLookupLanes(hn::Load(d, small[q]), hn::IndicesFromVec(d, i));
        else
            return hn::GatherIndex(d, arrays[q]->data(), i);
    }
    HWY_INLINE VI settledAt(VI i) const {
        const DI di;
        if constexpr (kSmall)
            return hn::TableLookupLanes(hn::Load(di, settled), hn::IndicesFromVec(di, i));
        else
            return hn::GatherIndex(di, t.settled.data(), i);
    }
    HWY_INLINE V3 three(Table x, VI i) const {
        return {(*this)(x, i), (*this)(Table(x + 1), i), (*this)(Table(x + 2), i)};
    }
};

// Whether every table Fetch reads fits in one vector of `lanes` lanes.
inline bool SmallTables(const AreaLightTable& t, size_t lanes) {
    return t.p0x.size() <= lanes && t.cdf.size() <= lanes && t.settled.size() <= lanes;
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
template <bool kSmall>
HWY_INLINE VI UpperBound(const Fetch<kSmall>& fetch, VI cdfBase, VI count, VF u) {
    const AreaLightTable& t = fetch.t;
    const DF d;
    const DI di;
    VI first = hn::Set(di, 1);
    for (int32_t left = t.maxTriangles; left > 0; left >>= 1) {
        const auto active = count > hn::Zero(di);
        const VI step = hn::ShiftRight<1>(count);
        const VI it = first + step;
        const VF value = fetch(fetch.kCdf, hn::IfThenElse(active, cdfBase + it, cdfBase));
        const auto advance = hn::And(active, hn::RebindMask(di, hn::Not(u < value)));
        first = hn::IfThenElse(advance, it + hn::Set(di, 1), first);
        count = hn::IfThenElse(advance, count - step - hn::Set(di, 1),
                               hn::IfThenElse(active, step, count));
    }
    return first;
}

// Scene::sampleEmitter, then DiscretePDF::sampleReuse over the emitter's triangles: the
// emitter, the triangle (an index into the triangle arrays) and the reused number.
template <bool kOne, bool kSmall>
HWY_INLINE void PickTriangle(const Fetch<kSmall>& fetch, VF uSelect, VF u, VI& e, VI& tri,
                             VF& uTriangle) {
    const AreaLightTable& t = fetch.t;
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
    VI i = UpperBound(fetch, cdfBase, count, u) - hn::Set(di, 1);
    i = hn::Min(i, count - hn::Set(di, 1));
    const VI f = fetch.settledAt(firstTriangle + i);
    const VF c0 = fetch(fetch.kCdf, cdfBase + f);
    const VF c1 = fetch(fetch.kCdf, cdfBase + f + hn::Set(di, 1));
    const VF p = c1 - c0;
    const VF zero = hn::Zero(d);
    const VF reused = hn::Min(hn::Max((u - c0) / p, zero), hn::Set(d, 0x1.fffffep-1f));
    uTriangle = hn::IfThenElseZero(p > zero, reused);
    tri = firstTriangle + f;
}

template <bool kOne, bool kSmall>
HWY_INLINE void SampleVector(const Fetch<kSmall>& fetch, const L& l, size_t k) {
    const AreaLightTable& t = fetch.t;
    const DF d;
    const DI di;
    const VF zero = hn::Zero(d), one = hn::Set(d, 1.0f);
    VI e, tri;
    VF uTriangle;
    PickTriangle<kOne>(fetch, hn::LoadU(d, l.in[L::kUSelect] + k), hn::LoadU(d, l.in[L::kU0] + k),
                       e, tri, uTriangle);

    // warp::squareToUniformTriangle, then the point Mesh::samplePosition makes of it.
    const VF su = hn::Sqrt(uTriangle);
    const VF bx = one - su;
    const VF by = hn::LoadU(d, l.in[L::kU1] + k) * su;
    const VF b0 = one - bx - by;
    const V3 p0 = fetch.three(fetch.kP0X, tri);
    const V3 p1 = fetch.three(fetch.kP1X, tri);
    const V3 p2 = fetch.three(fetch.kP2X, tri);
    const V3 pos{p0.x * b0 + p1.x * bx + p2.x * by, p0.y * b0 + p1.y * bx + p2.y * by,
                 p0.z * b0 + p1.z * bx + p2.z * by};
    const V3 n = fetch.three(fetch.kNX, tri);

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

template <bool kOne, bool kSmall>
void SampleAll(const AreaLightTable& t, const L& l) {
    const size_t lanes = hn::Lanes(DF());
    const Fetch<kSmall> fetch(t);
    for (size_t k = 0; k < l.n; k += lanes) SampleVector<kOne>(fetch, l, k);
}

bool SampleAreaLights(const AreaLightTable& t, const AreaLightLanes& l) {
    const bool one = t.emitterCount() == 1, small = SmallTables(t, hn::Lanes(DF()));
    if (one && small) SampleAll<true, true>(t, l);
    if (one && !small) SampleAll<true, false>(t, l);
    if (!one && small) SampleAll<false, true>(t, l);
    if (!one && !small) SampleAll<false, false>(t, l);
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
