// How a path draws its sample dimensions. Every path allots them the same way, whatever its
// strategy and whichever of them it uses, so that the dimension of a decision depends only on
// the bounce it belongs to: the camera first, then per bounce light selection, light
// position, BSDF and roulette. Structured (QMC) samplers then see each decision in a fixed
// dimension, and the scalar and wavefront renderers draw identical numbers for a path.
//
// Every 2D decision starts at an even dimension: samplers that stratify pairs of dimensions
// (2k, 2k+1) jointly (sobol) then stratify each 2D decision as a whole. The two 1D decisions
// of a bounce share the last pair.
#pragma once

#include <cstdint>

namespace tessera::pathdim {

constexpr uint32_t kFilm = 0;         // 2D: position inside the pixel
constexpr uint32_t kLens = 2;         // 2D: aperture
constexpr uint32_t kFirstBounce = 4;  // the first vertex after the camera

// Within one bounce.
constexpr uint32_t kLightPoint = 0;   // 2D: where on the emitter
constexpr uint32_t kBsdf = 2;         // 2D: lobe and direction
constexpr uint32_t kLightSelect = 4;  // 1D: which emitter
constexpr uint32_t kRoulette = 5;     // 1D
constexpr uint32_t kPerBounce = 6;
static_assert(kFilm % 2 == 0 && kLens % 2 == 0 && kFirstBounce % 2 == 0 && kLightPoint % 2 == 0 &&
                  kBsdf % 2 == 0 && kPerBounce % 2 == 0,
              "2D decisions start at even dimensions");

// First dimension of bounce `b` (0 at the first hit).
constexpr uint32_t bounce(uint32_t b) { return kFirstBounce + kPerBounce * b; }

}  // namespace tessera::pathdim
