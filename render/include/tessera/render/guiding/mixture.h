// The sampling mixture of the guided path tracer (path_guided) at one vertex: its BSDF with
// probability alpha, else its spatial leaf's guide. The scalar loop and the wavefront
// renderer both sample and weigh through it, so that they compute the same paths.
#pragma once

#include <algorithm>
#include <cmath>

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/geometry/intersection.h"
#include "tessera/render/guiding/sd_tree.h"
#include "tessera/render/integrators/path_tracer.h"

namespace tessera {

struct Mixture {
    const BSDF& bsdf;
    const Guide& guide;
    const Intersection& its;
    uint32_t leaf = 0;
    bool hasGuide = false;
    float alpha = 1;  // 1: the BSDF alone (no guide learnt here, or no smooth lobe)

    bool guided() const { return alpha < 1; }
    // The mixture's density of local direction b.wo; also the BSDF's (pb) and, where the
    // vertex is guided, the guide's (pg, looked up unless it is known, i.e. not negative).
    float pdf(const BSDFQueryRecord& b, float& pb, float& pg) const {
        pb = bsdf.pdf(b);
        if (!guided()) return pb;
        if (pg < 0) pg = guide.pdf(leaf, its.toWorld(b.wo));
        return alpha * pb + (1 - alpha) * pg;
    }
    // Samples b.wo; returns f |cos| / pdf, with pdf the mixture's density (0 for a delta
    // lobe, whose weight is the BSDF's over the chance alpha of picking it).
    Color3f sample(BSDFQueryRecord& b, Point2f u, float& pdf, float& pb, float& pg) const {
        pdf = 0;
        if (!guided()) {
            Color3f w = bsdf.sample(b, u);
            if (!w.isZero() && b.measure != Measure::Discrete) pdf = pb = bsdf.pdf(b);
            return w;
        }
        // One number picks the strategy; what is left of it is the strategy's own.
        const bool fromBsdf = u.x < alpha;
        u.x = fromBsdf ? u.x / alpha : (u.x - alpha) / (1 - alpha);
        u.x = std::clamp(u.x, 0.0f, 0x1.fffffep-1f);
        Color3f w(1.0f);
        if (fromBsdf) {
            w = bsdf.sample(b, u);
        } else {
            b.wo = its.toLocal(guide.sample(leaf, u, pg));
            b.measure = Measure::SolidAngle;
            b.eta = 1;
        }
        // A delta lobe only the BSDF branch can pick, with probability alpha.
        if (b.measure == Measure::Discrete) return w / alpha;
        if (w.isZero()) return w;
        pdf = this->pdf(b, pb, pg);
        return pdf > 0 ? bsdf.eval(b) * (std::abs(Frame::cosTheta(b.wo)) / pdf) : Color3f(0.0f);
    }
};

// The mixture at a vertex on surface `its` with BSDF `bsdf`, under guide sampling g.
inline Mixture mixtureAt(const GuideSampling& g, const Intersection& its, const BSDF& bsdf) {
    Mixture m{bsdf, *g.guide, its};
    if (!bsdf.hasSmoothComponent()) return m;
    m.leaf = g.guide->leafOf(its.p);
    m.hasGuide = g.guide->hasEnergy(m.leaf);
    if (m.hasGuide)
        m.alpha = g.learnFraction ? g.guide->bsdfFraction(m.leaf, g.bsdfFraction) : g.bsdfFraction;
    return m;
}

}  // namespace tessera
