// Helpers shared by the statistical tests: seeded uniforms, t and z thresholds, the
// Kolmogorov-Smirnov statistic, means with standard errors, Gauss-Legendre cells. The χ²
// test is Nori's, in nori_tests/hypothesis.h.
#pragma once

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace tessera::stats {

// Uniform floats in [0, 1) from a fixed-seed 64-bit Mersenne Twister; the conversion is ours,
// since std::uniform_real_distribution's is implementation-defined.
class Uniform {
public:
    explicit Uniform(uint64_t seed) : rng_(seed) {}
    float operator()() { return float(rng_() >> 40) * 0x1p-24f; }

private:
    std::mt19937_64 rng_;
};

// Two-sided threshold |z| for significance `alpha` under the standard normal.
inline double zThreshold(double alpha) {
    return boost::math::quantile(boost::math::complement(boost::math::normal(), alpha / 2));
}

// Two-sided threshold |t| for significance `alpha` with `dof` degrees of freedom.
inline double tThreshold(double alpha, double dof) {
    return boost::math::quantile(boost::math::complement(boost::math::students_t(dof), alpha / 2));
}

// Kolmogorov-Smirnov statistic of u against U(0, 1).
inline double ksStatistic(std::vector<double> u) {
    std::sort(u.begin(), u.end());
    double d = 0;
    const double n = double(u.size());
    for (size_t i = 0; i < u.size(); ++i)
        d = std::max({d, double(i + 1) / n - u[i], u[i] - double(i) / n});
    return d;
}

struct MeanEstimate {
    double mean = 0, stdError = 0;
    size_t n = 0;
};

// Mean and standard error of independent, identically distributed values.
inline MeanEstimate meanOf(const std::vector<double>& v) {
    MeanEstimate e;
    e.n = v.size();
    for (double x : v) e.mean += x;
    e.mean /= double(v.size());
    double ss = 0;
    for (double x : v) ss += (x - e.mean) * (x - e.mean);
    e.stdError = std::sqrt(ss / double(v.size() - 1) / double(v.size()));
    return e;
}

// Gauss-Legendre 4-point nodes and weights on [-1, 1]: exact for polynomials of degree 7 and
// never evaluates the integrand on a cell boundary (where densities may jump).
constexpr double kGLNodes[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                                0.8611363115940526};
constexpr double kGLWeights[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                                  0.3478548451374538};

template <typename F>
double integrate2D(F&& f, double x0, double x1, double y0, double y1) {
    double hx = 0.5 * (x1 - x0), hy = 0.5 * (y1 - y0), s = 0;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            s += kGLWeights[i] * kGLWeights[j] *
                 f(x0 + hx * (kGLNodes[i] + 1), y0 + hy * (kGLNodes[j] + 1));
    return s * hx * hy;
}

}  // namespace tessera::stats
