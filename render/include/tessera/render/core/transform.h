// Affine/projective 4x4 transform with its inverse kept alongside, as in Nori and pbrt.
#pragma once

#include <array>

#include "tessera/render/core/ray.h"
#include "tessera/render/core/vector.h"

namespace tessera {

struct Matrix4f {
    // Row-major: m[row][col].
    std::array<std::array<double, 4>, 4> m{};
    static Matrix4f identity();
    Matrix4f operator*(const Matrix4f& o) const;
    // Returns false when the matrix is singular (or nearly so).
    bool inverse(Matrix4f& out) const;
    Matrix4f transpose() const;
};

class Transform {
public:
    Transform() : m_(Matrix4f::identity()), inv_(Matrix4f::identity()) {}
    Transform(const Matrix4f& m, const Matrix4f& inv) : m_(m), inv_(inv) {}
    // Fails (returns false) on a singular matrix.
    static bool fromMatrix(const Matrix4f& m, Transform& out);

    static Transform translate(const Vec3f& t);
    static Transform scale(const Vec3f& s);
    static Transform rotate(const Vec3f& axis, float angleDeg);
    // Camera-to-world frame: +z looks from origin to target, +y is up, x = up x dir (Nori).
    static bool lookAt(const Vec3f& origin, const Vec3f& target, const Vec3f& up, Transform& out);

    Transform operator*(const Transform& o) const { return {m_ * o.m_, o.inv_ * inv_}; }
    Transform inverse() const { return {inv_, m_}; }
    const Matrix4f& matrix() const { return m_; }
    const Matrix4f& inverseMatrix() const { return inv_; }

    Point3f point(const Point3f& p) const;
    Vector3f vector(const Vector3f& v) const;
    // Normals transform by the inverse transpose; the result is not normalised.
    Normal3f normal(const Normal3f& n) const;
    Ray3f ray(const Ray3f& r) const;
    // True when the transform flips handedness (negative determinant of the linear part).
    bool flipsHandedness() const;

private:
    Matrix4f m_, inv_;
};

}  // namespace tessera
