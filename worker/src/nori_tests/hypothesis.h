// Hypothesis tests and numerical integration behind Nori's ttest / chi2test, after Nori's
// (and Mitsuba's) hypothesis.h, with Boost.Math supplying the Student-t and chi-square
// distributions.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace tessera::hypothesis {

struct Result {
    bool passed = false;
    double statistic = 0;  // t or chi^2
    double pValue = 0;
    double alpha = 0;      // the Šidák-corrected level the p-value was compared against
    int dof = 0;
    std::string message;   // why it failed, or notes (pooled cells)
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
double adaptiveSimpson2D(const std::function<double(double, double)>& f, double x0, double y0,
                         double x1, double y1, double eps, int minDepth = 5, int maxDepth = 12);

// Regularised incomplete functions exposed for the unit test against tabulated values.
double studentTComplementCdf(double t, double dof);  // P(T > t)
double chi2ComplementCdf(double x, double dof);      // P(X > x)

}  // namespace tessera::hypothesis
