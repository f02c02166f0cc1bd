/* Plugin `diffuse` (bsdf): ideal Lambertian reflector.
 *
 * Parameters:
 *   color albedo  reflectance in [0, 1] (default 0.5)
 *
 * Importance sampled with a cosine-weighted hemisphere, so the sample weight is the albedo.
 */
#include <algorithm>

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/frame.h"
#include "tessera/render/core/warp.h"
#include "tessera/render/core/warp_lanes.h"

namespace tessera {

class Diffuse final : public BatchedBSDF<Diffuse> {
public:
    explicit Diffuse(const PropertyList& p) {
        albedo_ = p.getColor("albedo", Color3f(0.5f));
        // A negative albedo makes negative radiance that the error estimate and the tone
        // mapping cannot recover from; NaN never parses, but a plugin may be built from code.
        if (!albedo_.isValid()) p.fail("albedo", "must be finite and non-negative");
    }

    Color3f eval(const BSDFQueryRecord& r) const override {
        if (r.measure != Measure::SolidAngle || Frame::cosTheta(r.wi) <= 0 ||
            Frame::cosTheta(r.wo) <= 0)
            return Color3f(0.0f);
        return albedo_ * kInvPi;
    }
    float pdf(const BSDFQueryRecord& r) const override {
        if (r.measure != Measure::SolidAngle || Frame::cosTheta(r.wi) <= 0 ||
            Frame::cosTheta(r.wo) <= 0)
            return 0.0f;
        return kInvPi * Frame::cosTheta(r.wo);
    }
    Color3f sample(BSDFQueryRecord& r, const Point2f& s) const override {
        if (Frame::cosTheta(r.wi) <= 0) return Color3f(0.0f);
        r.measure = Measure::SolidAngle;
        r.wo = warp::squareToCosineHemisphere(s);
        r.eta = 1.0f;
        // A direction exactly in the tangent plane has zero density: refuse it rather than
        // return albedo with an infinite 1/pdf hidden behind it.
        if (Frame::cosTheta(r.wo) <= 0) return Color3f(0.0f);
        return albedo_;
    }
    // sample() and pdf() for every lane, with the directions drawn over SIMD lanes
    // (warp_lanes.h: sample()'s bit for bit).
    void sampleBatch(const BSDFBatch& b) const override {
        constexpr uint32_t kChunk = kWarpLanePad;
        alignas(64) float u0[kChunk], u1[kChunk], x[kChunk], y[kChunk], z[kChunk];
        for (uint32_t base = 0; base < b.n; base += kChunk) {
            const uint32_t n = std::min(kChunk, b.n - base);
            const uint32_t* lanes = b.lanes + base;
            for (uint32_t k = 0; k < n; ++k) u0[k] = b.u[lanes[k]].x, u1[k] = b.u[lanes[k]].y;
            std::fill(u0 + n, u0 + kChunk, 0.5f), std::fill(u1 + n, u1 + kChunk, 0.5f);
            CosineHemisphereLanes l;
            l.n = n;
            l.in[CosineHemisphereLanes::kU0] = u0, l.in[CosineHemisphereLanes::kU1] = u1;
            l.out[CosineHemisphereLanes::kX] = x, l.out[CosineHemisphereLanes::kY] = y;
            l.out[CosineHemisphereLanes::kZ] = z;
            if (!cosineHemisphereLanes(l)) {
                BatchedBSDF<Diffuse>::sampleBatch({lanes, n, b.rec, b.u, b.value, b.pdf});
                continue;
            }
            for (uint32_t k = 0; k < n; ++k) {
                const uint32_t i = lanes[k];
                BSDFQueryRecord& r = b.rec[i];
                b.value[i] = Color3f(0.0f);
                b.pdf[i] = 0.0f;
                if (Frame::cosTheta(r.wi) <= 0) continue;
                r.measure = Measure::SolidAngle;
                r.wo = Vector3f(x[k], y[k], z[k]);
                r.eta = 1.0f;
                if (z[k] <= 0) continue;
                b.value[i] = albedo_;
                if (!albedo_.isZero()) b.pdf[i] = kInvPi * z[k];
            }
        }
    }
    bool hasSmoothComponent() const override { return true; }
    std::string toString() const override {
        return "diffuse(albedo=" + tessera::toString(albedo_) + ")";
    }

private:
    Color3f albedo_;
};

TESSERA_REGISTER_CLASS(Diffuse, "diffuse");

}  // namespace tessera
