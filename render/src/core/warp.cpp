#include "tessera/render/core/warp.h"

#include <cmath>

namespace tessera::warp {

namespace {

// sin and cos of |x| <= pi/4 by their Taylor polynomials to x^9 and x^10: the next terms are
// below 3e-9 there, under float rounding. No range reduction and no library call: the
// concentric mapping's angles never leave that range, and every diffuse bounce maps one.
float sinQuarter(float x) {
    const float x2 = x * x;
    return x +
           x * x2 * (-1.0f / 6 + x2 * (1.0f / 120 + x2 * (-1.0f / 5040 + x2 * (1.0f / 362880))));
}
float cosQuarter(float x) {
    const float x2 = x * x;
    return 1 + x2 * (-0.5f + x2 * (1.0f / 24 + x2 * (-1.0f / 720 + x2 * (1.0f / 40320 +
                                                                         x2 * (-1.0f / 3628800)))));
}

}  // namespace

// Shirley-Chiu concentric mapping: low distortion, so stratification survives the warp. The
// angle is pi/4 b/a, or pi/2 - pi/4 a/b where |b| >= |a|.
Point2f squareToUniformDisk(const Point2f& s) {
    float a = 2 * s.x - 1, b = 2 * s.y - 1;
    if (a == 0 && b == 0) return {0, 0};
    const bool wide = std::abs(a) > std::abs(b);
    const float r = wide ? a : b, other = wide ? b : a;
    const float t = (kPi / 4) * (other / r);
    const float c = cosQuarter(t), sn = sinQuarter(t);
    return {r * (wide ? c : sn), r * (wide ? sn : c)};
}

float squareToUniformDiskPdf(const Point2f& p) {
    return (p.x * p.x + p.y * p.y <= 1.0f) ? kInvPi : 0.0f;
}

Vector3f squareToUniformSphere(const Point2f& s) {
    float z = 1 - 2 * s.x;
    float r = safeSqrt(1 - z * z);
    float phi = 2 * kPi * s.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

float squareToUniformSpherePdf(const Vector3f&) { return kInvFourPi; }

Vector3f squareToUniformHemisphere(const Point2f& s) {
    float z = s.x;
    float r = safeSqrt(1 - z * z);
    float phi = 2 * kPi * s.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

float squareToUniformHemispherePdf(const Vector3f& v) { return v.z >= 0 ? kInvTwoPi : 0.0f; }

Vector3f squareToCosineHemisphere(const Point2f& s) {
    Point2f d = squareToUniformDisk(s);
    float z = safeSqrt(1 - d.x * d.x - d.y * d.y);
    return {d.x, d.y, z};
}

float squareToCosineHemispherePdf(const Vector3f& v) { return v.z > 0 ? v.z * kInvPi : 0.0f; }

Vector3f squareToUniformCone(const Point2f& s, float cosThetaMax) {
    float z = 1 - s.x * (1 - cosThetaMax);
    float r = safeSqrt(1 - z * z);
    float phi = 2 * kPi * s.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

float squareToUniformConePdf(const Vector3f& v, float cosThetaMax) {
    if (cosThetaMax >= 1) return 0.0f;
    return v.z >= cosThetaMax ? 1.0f / (2 * kPi * (1 - cosThetaMax)) : 0.0f;
}

Vector3f squareToBeckmann(const Point2f& s, float alpha) {
    // tan^2 theta = -alpha^2 log(1 - u); 1 - u keeps the argument in (0, 1].
    float tan2 = -alpha * alpha * std::log1p(-s.x);
    float cosTheta = 1.0f / std::sqrt(1 + tan2);
    float sinTheta = safeSqrt(1 - cosTheta * cosTheta);
    float phi = 2 * kPi * s.y;
    return {sinTheta * std::cos(phi), sinTheta * std::sin(phi), cosTheta};
}

float squareToBeckmannPdf(const Vector3f& m, float alpha) {
    if (m.z <= 0) return 0.0f;
    float c2 = m.z * m.z;
    float tan2 = std::max(0.0f, 1 - c2) / c2;
    float a2 = alpha * alpha;
    // D(m) cos(theta_m) = exp(-tan^2/a^2) / (pi a^2 cos^3)
    float v = std::exp(-tan2 / a2) / (kPi * a2 * c2 * m.z);
    return std::isfinite(v) ? v : 0.0f;
}

Point2f squareToUniformTriangle(const Point2f& s) {
    float su = std::sqrt(s.x);
    return {1 - su, s.y * su};
}

}  // namespace tessera::warp
