#pragma once

#include <cmath>

namespace tessera {

// Unpolarised Fresnel reflectance of a dielectric interface. cosThetaI is measured on the
// side of extIOR (negative: the ray arrives from inside, and the IORs swap).
inline float fresnelDielectric(float cosThetaI, float extIOR, float intIOR) {
    float etaI = extIOR, etaT = intIOR;
    if (extIOR == intIOR) return 0.0f;
    if (cosThetaI < 0.0f) {
        std::swap(etaI, etaT);
        cosThetaI = -cosThetaI;
    }
    cosThetaI = std::min(cosThetaI, 1.0f);
    float eta = etaI / etaT;
    float sinThetaTSqr = eta * eta * (1 - cosThetaI * cosThetaI);
    if (sinThetaTSqr >= 1.0f) return 1.0f;  // total internal reflection
    float cosThetaT = std::sqrt(std::max(0.0f, 1 - sinThetaTSqr));
    float Rs = (etaI * cosThetaI - etaT * cosThetaT) / (etaI * cosThetaI + etaT * cosThetaT);
    float Rp = (etaT * cosThetaI - etaI * cosThetaT) / (etaT * cosThetaI + etaI * cosThetaT);
    return 0.5f * (Rs * Rs + Rp * Rp);
}

}  // namespace tessera
