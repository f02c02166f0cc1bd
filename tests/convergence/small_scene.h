// Shared by the convergence tests: the project's scenes at a small size, and references.
#pragma once

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "project_scene.h"
#include "tessera/file.h"
#include "tessera/image.h"
#include "tessera/render/render/adaptive.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace testscenes {

using namespace tessera;

inline std::string readText(const std::string& p) {
    std::optional<std::string> text = readWholeFile(p);
    if (!text) throwError("cannot read {}", p);
    return *text;
}

struct Reference {
    Image image;
    double selfRelMSE = 0;  // its own expected relMSE, from its two halves
};

// `spp` samples in 8 passes, seed 1000003 (independent of the renders compared with it).
inline Reference renderReference(const Scene& scene, uint64_t spp) {
    AdaptiveRenderOptions o;
    o.maxSpp = spp;
    o.passSpp = spp / 8;
    o.tileSize = 32;
    o.seed = 1000003;
    Accumulator half;
    o.onPass = [&](size_t round, const job::JobImage& est, double) {
        if (round == 3) half = est.accumulator();
    };
    AdaptiveRenderResult r = renderAdaptive(scene, o);
    Reference ref;
    ref.image = r.image.resolve();
    Accumulator second = r.image.accumulator().since(half);
    // Two equal halves: relMSE(h0, h1) estimates 4x the full reference's own relMSE.
    ref.selfRelMSE = compareImages(half.resolve(), second.resolve()).relmse / 4;
    return ref;
}

}  // namespace testscenes
