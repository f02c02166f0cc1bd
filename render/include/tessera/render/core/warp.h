// Warping functions from the unit square to common domains, with their densities.
#pragma once

#include "tessera/render/core/vector.h"

namespace tessera::warp {

Point2f squareToUniformDisk(const Point2f& s);
float squareToUniformDiskPdf(const Point2f& p);

Vector3f squareToUniformSphere(const Point2f& s);
float squareToUniformSpherePdf(const Vector3f& v);

Vector3f squareToUniformHemisphere(const Point2f& s);
float squareToUniformHemispherePdf(const Vector3f& v);

Vector3f squareToCosineHemisphere(const Point2f& s);
float squareToCosineHemispherePdf(const Vector3f& v);

// Uniform in a spherical cap of directions with cos(theta) >= cosThetaMax around +z.
Vector3f squareToUniformCone(const Point2f& s, float cosThetaMax);
float squareToUniformConePdf(const Vector3f& v, float cosThetaMax);

// Beckmann microfacet normal distribution (D(m) cos(theta_m)), roughness alpha.
Vector3f squareToBeckmann(const Point2f& s, float alpha);
float squareToBeckmannPdf(const Vector3f& m, float alpha);

// Barycentric coordinates (b1, b2) uniform over a triangle.
Point2f squareToUniformTriangle(const Point2f& s);

}  // namespace tessera::warp
