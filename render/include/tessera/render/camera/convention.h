// The two conventions of Nori's perspective camera (`--camera-convention`).
#pragma once

#include <optional>
#include <string_view>

namespace tessera {

// Which way film x runs in camera space. Both lineages of Nori read the same XML:
// - Nori: today's Nori (and Mitsuba) map film x from 0 to 1 onto camera-space x from +1 to
//   -1, so camera +x, the lookat's "left" (up x dir), lands on the left of the image and a
//   plain lookat gives a right-way-round picture.
// - Nori2015: the 2015 ETH course code maps film x onto camera x from -1 to +1 (no flip);
//   its scenes look mirrored under today's convention, and the reverse.
enum class CameraConvention { Nori, Nori2015 };

// "nori" / "nori2015"; nullopt for any other name.
inline std::optional<CameraConvention> parseCameraConvention(std::string_view name) {
    if (name == "nori") return CameraConvention::Nori;
    if (name == "nori2015") return CameraConvention::Nori2015;
    return std::nullopt;
}

inline const char* cameraConventionName(CameraConvention c) {
    return c == CameraConvention::Nori2015 ? "nori2015" : "nori";
}

}  // namespace tessera
