// Hypothesis tests and numerical integration behind Nori's ttest / chi2test, after Nori's
// (and Mitsuba's) hypothesis.h, with Boost.Math supplying the Student-t and chi-square
// distributions.
#pragma once

#include <cmath>
#include <string>
#include <vector>

namespace tessera::hypothesis {

struct Result {
    bool passed = false;
    double statistic = 0;  // t or chi^2
    double pValue = 0;
    double alpha = 0;  // the Šidák-corrected level the p-value was compared against
    int dof = 0;
    std::string message;  // why it failed, or notes (pooled cells)
};

// Per-test level such that `numTests` independent tests together reject a true null
// hypothesis with probability `significanceLevel` (Šidák).
double sidak(double significanceLevel, int numTests);

// Two-sided one-sample Student's t-test of "the mean is `reference`". The variance is
// floored at 1e-4 (Nori's Epsilon) so that a zero-variance estimator that is off by a
// rounding error does not fail.
Result studentsTTest(double sampleMean, double sampleVariance, double reference,
                     long long sampleCount, double significanceLevel, int numTests);

// Pearson's chi-square goodness-of-fit test of observed against expected cell counts.
// Cells whose expected count is below `minExpFrequency` are pooled (in increasing order of
// expectation, until the pool reaches it); observations in a cell of zero expectation beyond
// a 1e-5 share of the samples reject outright.
Result chi2Test(const std::vector<double>& observed, const std::vector<double>& expected,
                long long sampleCount, double minExpFrequency, double significanceLevel,
                int numTests);

// Adaptive Simpson quadrature of f over [x0, x1] x [y0, y1] (nested 1-D rules). Every
// interval is split at least 2^minDepth times before the error estimate is trusted, so that
// narrow peaks (a Beckmann lobe of roughness 0.01) cannot slip between the first nodes.
// A template so that the millions of integrand calls of a chi2test inline.
namespace detail {
template <typename F>
double simpson1D(const F& f, double a, double b, double fa, double fm, double fb, double whole,
                 double eps, int depth, int minDepth, int maxDepth) {
    double m = 0.5 * (a + b);
    double flm = f(0.5 * (a + m)), frm = f(0.5 * (m + b));
    double h = (b - a) / 12.0;
    double left = h * (fa + 4 * flm + fm);
    double right = h * (fm + 4 * frm + fb);
    double delta = left + right - whole;
    if (depth >= maxDepth || (depth >= minDepth && std::abs(delta) <= 15 * eps))
        return left + right + delta / 15.0;
    return simpson1D(f, a, m, fa, flm, fm, left, 0.5 * eps, depth + 1, minDepth, maxDepth) +
           simpson1D(f, m, b, fm, frm, fb, right, 0.5 * eps, depth + 1, minDepth, maxDepth);
}

template <typename F>
double adaptiveSimpson(const F& f, double a, double b, double eps, int minDepth, int maxDepth) {
    double fa = f(a), fb = f(b), fm = f(0.5 * (a + b));
    double whole = (b - a) / 6.0 * (fa + 4 * fm + fb);
    return simpson1D(f, a, b, fa, fm, fb, whole, eps, 0, minDepth, maxDepth);
}
}  // namespace detail

template <typename F>
double adaptiveSimpson2D(const F& f, double x0, double y0, double x1, double y1, double eps,
                         int minDepth = 5, int maxDepth = 12) {
    auto inner = [&](double x) {
        return detail::adaptiveSimpson([&](double y) { return f(x, y); }, y0, y1, eps, minDepth,
                                       maxDepth);
    };
    return detail::adaptiveSimpson(inner, x0, x1, eps, minDepth, maxDepth);
}

// Regularised incomplete functions exposed for the unit test against tabulated values.
double studentTComplementCdf(double t, double dof);  // P(T > t)
double chi2ComplementCdf(double x, double dof);      // P(X > x)

}  // namespace tessera::hypothesis
