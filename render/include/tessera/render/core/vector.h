// Small fixed-size vector types. Hand-written rather than Eigen: the renderer needs only
// 2- and 3-vectors, and keeping them trivial aggregates keeps compile times short and the
// hot loops free of expression templates.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

namespace tessera {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 0.31830988618379067154f;
constexpr float kInvTwoPi = 0.15915494309189533577f;
constexpr float kInvFourPi = 0.07957747154594766788f;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

inline float degToRad(float d) { return d * (kPi / 180.0f); }
inline float safeSqrt(float v) { return std::sqrt(std::max(v, 0.0f)); }

struct Vec2f {
    float x = 0, y = 0;
    constexpr Vec2f() = default;
    constexpr Vec2f(float x_, float y_) : x(x_), y(y_) {}
    float operator[](int i) const { return i == 0 ? x : y; }
    float& operator[](int i) { return i == 0 ? x : y; }
    Vec2f operator+(Vec2f o) const { return {x + o.x, y + o.y}; }
    Vec2f operator-(Vec2f o) const { return {x - o.x, y - o.y}; }
    Vec2f operator*(float s) const { return {x * s, y * s}; }
};

struct Vec3f {
    float x = 0, y = 0, z = 0;
    constexpr Vec3f() = default;
    constexpr Vec3f(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
    constexpr explicit Vec3f(float s) : x(s), y(s), z(s) {}
    float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    Vec3f operator+(const Vec3f& o) const { return {x + o.x, y + o.y, z + o.z}; }
    Vec3f operator-(const Vec3f& o) const { return {x - o.x, y - o.y, z - o.z}; }
    Vec3f operator-() const { return {-x, -y, -z}; }
    Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
    Vec3f operator/(float s) const { return *this * (1.0f / s); }
    Vec3f& operator+=(const Vec3f& o) {
        x += o.x;
        y += o.y;
        z += o.z;
        return *this;
    }
    Vec3f& operator-=(const Vec3f& o) {
        x -= o.x;
        y -= o.y;
        z -= o.z;
        return *this;
    }
    Vec3f& operator*=(float s) {
        x *= s;
        y *= s;
        z *= s;
        return *this;
    }
    bool operator==(const Vec3f& o) const { return x == o.x && y == o.y && z == o.z; }
    float maxAbs() const { return std::max({std::abs(x), std::abs(y), std::abs(z)}); }
    bool isFinite() const { return std::isfinite(x) && std::isfinite(y) && std::isfinite(z); }
};
inline Vec3f operator*(float s, const Vec3f& v) { return v * s; }
inline float dot(const Vec3f& a, const Vec3f& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3f cross(const Vec3f& a, const Vec3f& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float squaredNorm(const Vec3f& v) { return dot(v, v); }
inline float norm(const Vec3f& v) { return std::sqrt(dot(v, v)); }
inline Vec3f normalize(const Vec3f& v) {
    float n = norm(v);
    return n > 0 ? v / n : v;
}
inline Vec3f vmin(const Vec3f& a, const Vec3f& b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
inline Vec3f vmax(const Vec3f& a, const Vec3f& b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
inline Vec3f vabs(const Vec3f& a) { return {std::abs(a.x), std::abs(a.y), std::abs(a.z)}; }

using Point3f = Vec3f;
using Normal3f = Vec3f;
using Vector3f = Vec3f;
using Point2f = Vec2f;

// Linear RGB radiance / reflectance.
struct Color3f {
    float r = 0, g = 0, b = 0;
    constexpr Color3f() = default;
    constexpr Color3f(float r_, float g_, float b_) : r(r_), g(g_), b(b_) {}
    constexpr explicit Color3f(float s) : r(s), g(s), b(s) {}
    float operator[](int i) const { return i == 0 ? r : (i == 1 ? g : b); }
    float& operator[](int i) { return i == 0 ? r : (i == 1 ? g : b); }
    Color3f operator+(const Color3f& o) const { return {r + o.r, g + o.g, b + o.b}; }
    Color3f operator-(const Color3f& o) const { return {r - o.r, g - o.g, b - o.b}; }
    Color3f operator*(const Color3f& o) const { return {r * o.r, g * o.g, b * o.b}; }
    Color3f operator/(const Color3f& o) const { return {r / o.r, g / o.g, b / o.b}; }
    Color3f operator*(float s) const { return {r * s, g * s, b * s}; }
    Color3f operator/(float s) const { return *this * (1.0f / s); }
    Color3f& operator+=(const Color3f& o) {
        r += o.r;
        g += o.g;
        b += o.b;
        return *this;
    }
    Color3f& operator*=(const Color3f& o) {
        r *= o.r;
        g *= o.g;
        b *= o.b;
        return *this;
    }
    Color3f& operator*=(float s) {
        r *= s;
        g *= s;
        b *= s;
        return *this;
    }
    bool isZero() const { return r == 0 && g == 0 && b == 0; }
    float maxCoeff() const { return std::max({r, g, b}); }
    float mean() const { return (r + g + b) * (1.0f / 3.0f); }
    // Rec. 709 luminance, as Nori's Color3f::getLuminance.
    float luminance() const { return 0.212671f * r + 0.715160f * g + 0.072169f * b; }
    // A sample is valid only when every channel is finite and non-negative.
    bool isValid() const {
        return std::isfinite(r) && std::isfinite(g) && std::isfinite(b) && r >= 0 && g >= 0 &&
               b >= 0;
    }
};
inline Color3f operator*(float s, const Color3f& c) { return c * s; }

std::string toString(const Vec3f& v);
std::string toString(const Color3f& c);

}  // namespace tessera
