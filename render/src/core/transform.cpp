#include "tessera/render/core/transform.h"

#include <cmath>

namespace tessera {

Matrix4f Matrix4f::identity() {
    Matrix4f r;
    for (int i = 0; i < 4; ++i) r.m[i][i] = 1.0;
    return r;
}

Matrix4f Matrix4f::operator*(const Matrix4f& o) const {
    Matrix4f r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += m[i][k] * o.m[k][j];
            r.m[i][j] = s;
        }
    return r;
}

Matrix4f Matrix4f::transpose() const {
    Matrix4f r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r.m[i][j] = m[j][i];
    return r;
}

// Gauss-Jordan elimination with partial pivoting, in double precision so that scene
// transforms with large scale ranges (1e-4 .. 1e4) keep their inverse accurate.
bool Matrix4f::inverse(Matrix4f& out) const {
    double a[4][8];
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            a[i][j] = m[i][j];
            a[i][j + 4] = (i == j) ? 1.0 : 0.0;
        }
    double scale = 0;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) scale = std::max(scale, std::abs(m[i][j]));
    if (scale == 0 || !std::isfinite(scale)) return false;
    for (int c = 0; c < 4; ++c) {
        int piv = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::abs(a[r][c]) > std::abs(a[piv][c])) piv = r;
        if (std::abs(a[piv][c]) <= 1e-300 || std::abs(a[piv][c]) < scale * 1e-15) return false;
        if (piv != c)
            for (int j = 0; j < 8; ++j) std::swap(a[c][j], a[piv][j]);
        double inv = 1.0 / a[c][c];
        for (int j = 0; j < 8; ++j) a[c][j] *= inv;
        for (int r = 0; r < 4; ++r) {
            if (r == c) continue;
            double f = a[r][c];
            if (f == 0) continue;
            for (int j = 0; j < 8; ++j) a[r][j] -= f * a[c][j];
        }
    }
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) out.m[i][j] = a[i][j + 4];
    return true;
}

bool Transform::fromMatrix(const Matrix4f& m, Transform& out) {
    Matrix4f inv;
    if (!m.inverse(inv)) return false;
    out = Transform(m, inv);
    return true;
}

Transform Transform::translate(const Vec3f& t) {
    Matrix4f m = Matrix4f::identity(), inv = Matrix4f::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][3] = t[i];
        inv.m[i][3] = -t[i];
    }
    return {m, inv};
}

Transform Transform::scale(const Vec3f& s) {
    Matrix4f m = Matrix4f::identity(), inv = Matrix4f::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][i] = s[i];
        inv.m[i][i] = 1.0 / s[i];
    }
    return {m, inv};
}

Transform Transform::rotate(const Vec3f& axisIn, float angleDeg) {
    double ax = axisIn.x, ay = axisIn.y, az = axisIn.z;
    double len = std::sqrt(ax * ax + ay * ay + az * az);
    ax /= len, ay /= len, az /= len;
    double th = angleDeg * M_PI / 180.0;
    double c = std::cos(th), s = std::sin(th), t = 1 - c;
    Matrix4f m = Matrix4f::identity();
    m.m[0][0] = t * ax * ax + c;
    m.m[0][1] = t * ax * ay - s * az;
    m.m[0][2] = t * ax * az + s * ay;
    m.m[1][0] = t * ax * ay + s * az;
    m.m[1][1] = t * ay * ay + c;
    m.m[1][2] = t * ay * az - s * ax;
    m.m[2][0] = t * ax * az - s * ay;
    m.m[2][1] = t * ay * az + s * ax;
    m.m[2][2] = t * az * az + c;
    return {m, m.transpose()};
}

bool Transform::lookAt(const Vec3f& origin, const Vec3f& target, const Vec3f& up, Transform& out) {
    double d[3] = {double(target.x) - origin.x, double(target.y) - origin.y,
                   double(target.z) - origin.z};
    double dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(dl > 0)) return false;
    for (double& v : d) v /= dl;
    double u[3] = {up.x, up.y, up.z};
    double ul = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    if (!(ul > 0)) return false;
    for (double& v : u) v /= ul;
    // left = up x dir
    double l[3] = {u[1] * d[2] - u[2] * d[1], u[2] * d[0] - u[0] * d[2], u[0] * d[1] - u[1] * d[0]};
    double ll = std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
    if (!(ll > 1e-12)) return false;
    for (double& v : l) v /= ll;
    // newUp = dir x left
    double nu[3] = {d[1] * l[2] - d[2] * l[1], d[2] * l[0] - d[0] * l[2],
                    d[0] * l[1] - d[1] * l[0]};
    Matrix4f m = Matrix4f::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][0] = l[i];
        m.m[i][1] = nu[i];
        m.m[i][2] = d[i];
    }
    m.m[0][3] = origin.x;
    m.m[1][3] = origin.y;
    m.m[2][3] = origin.z;
    return fromMatrix(m, out);
}

Point3f Transform::point(const Point3f& p) const {
    const auto& a = m_.m;
    double x = a[0][0] * p.x + a[0][1] * p.y + a[0][2] * p.z + a[0][3];
    double y = a[1][0] * p.x + a[1][1] * p.y + a[1][2] * p.z + a[1][3];
    double z = a[2][0] * p.x + a[2][1] * p.y + a[2][2] * p.z + a[2][3];
    double w = a[3][0] * p.x + a[3][1] * p.y + a[3][2] * p.z + a[3][3];
    return {float(x / w), float(y / w), float(z / w)};
}

Vector3f Transform::vector(const Vector3f& v) const {
    const auto& a = m_.m;
    return {float(a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z),
            float(a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z),
            float(a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z)};
}

Normal3f Transform::normal(const Normal3f& n) const {
    const auto& a = inv_.m;
    return {float(a[0][0] * n.x + a[1][0] * n.y + a[2][0] * n.z),
            float(a[0][1] * n.x + a[1][1] * n.y + a[2][1] * n.z),
            float(a[0][2] * n.x + a[1][2] * n.y + a[2][2] * n.z)};
}

Ray3f Transform::ray(const Ray3f& r) const { return {point(r.o), vector(r.d), r.mint, r.maxt}; }

bool Transform::flipsHandedness() const {
    const auto& a = m_.m;
    double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                 a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                 a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    return det < 0;
}

}  // namespace tessera
