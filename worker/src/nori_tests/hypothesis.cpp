#include "nori_tests/hypothesis.h"

#include <fmt/format.h>

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <numeric>

namespace tessera::hypothesis {

double sidak(double significanceLevel, int numTests) {
    return 1.0 - std::pow(1.0 - significanceLevel, 1.0 / std::max(1, numTests));
}

double studentTComplementCdf(double t, double dof) {
    boost::math::students_t dist(dof);
    return boost::math::cdf(boost::math::complement(dist, t));
}

double chi2ComplementCdf(double x, double dof) {
    boost::math::chi_squared dist(dof);
    return boost::math::cdf(boost::math::complement(dist, x));
}

Result studentsTTest(double mean, double variance, double reference, long long n,
                     double significanceLevel, int numTests) {
    Result r;
    r.alpha = sidak(significanceLevel, numTests);
    r.dof = int(std::min<long long>(n - 1, 1 << 30));
    if (n < 2 || !std::isfinite(mean) || !std::isfinite(variance)) {
        r.message = "the estimate is not finite or has fewer than 2 samples";
        return r;
    }
    r.statistic = std::abs(mean - reference) * std::sqrt(double(n) / std::max(variance, 1e-4));
    r.pValue = 2.0 * studentTComplementCdf(r.statistic, double(n - 1));
    r.passed = r.pValue >= r.alpha;
    if (!r.passed)
        r.message = fmt::format("mean {:.6g} differs from the reference {:.6g}", mean, reference);
    return r;
}

Result chi2Test(const std::vector<double>& obs, const std::vector<double>& exp, long long n,
                double minExp, double significanceLevel, int numTests) {
    Result r;
    r.alpha = sidak(significanceLevel, numTests);
    std::vector<size_t> order(obs.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return exp[a] < exp[b]; });
    double pooledObs = 0, pooledExp = 0, chsq = 0;
    int pooledCells = 0, dof = 0;
    for (size_t i : order) {
        if (exp[i] == 0) {
            // Rounding can put a stray sample where the density is zero; more than that
            // means sample() produces directions pdf() denies.
            if (obs[i] > double(n) * 1e-5) {
                r.message = fmt::format(
                    "{} samples in a cell of expected frequency 0 (cell {})", obs[i], i);
                return r;
            }
        } else if (exp[i] < minExp || (pooledExp > 0 && pooledExp < minExp)) {
            pooledObs += obs[i];
            pooledExp += exp[i];
            ++pooledCells;
        } else {
            double d = obs[i] - exp[i];
            chsq += d * d / exp[i];
            ++dof;
        }
    }
    if (pooledExp > 0 || pooledObs > 0) {
        r.message = fmt::format("pooled {} cells to reach an expected frequency of at least {}",
                                pooledCells, minExp);
        if (pooledExp > 0) {
            double d = pooledObs - pooledExp;
            chsq += d * d / pooledExp;
            ++dof;
        }
    }
    dof -= 1;  // all parameters known: only the fixed total removes a degree of freedom
    r.dof = dof;
    r.statistic = chsq;
    if (dof <= 0) {
        r.message = fmt::format("too few degrees of freedom ({})", dof);
        return r;
    }
    r.pValue = chi2ComplementCdf(chsq, double(dof));
    r.passed = std::isfinite(r.pValue) && r.pValue >= r.alpha;
    return r;
}

namespace {

double simpson1D(const std::function<double(double)>& f, double a, double b, double fa,
                 double fm, double fb, double whole, double eps, int depth, int minDepth,
                 int maxDepth) {
    double m = 0.5 * (a + b);
    double lm = 0.5 * (a + m), rm = 0.5 * (m + b);
    double flm = f(lm), frm = f(rm);
    double h = (b - a) / 12.0;
    double left = h * (fa + 4 * flm + fm);
    double right = h * (fm + 4 * frm + fb);
    double delta = left + right - whole;
    if (depth >= maxDepth || (depth >= minDepth && std::abs(delta) <= 15 * eps))
        return left + right + delta / 15.0;
    return simpson1D(f, a, m, fa, flm, fm, left, 0.5 * eps, depth + 1, minDepth, maxDepth) +
           simpson1D(f, m, b, fm, frm, fb, right, 0.5 * eps, depth + 1, minDepth, maxDepth);
}

double adaptiveSimpson(const std::function<double(double)>& f, double a, double b, double eps,
                       int minDepth, int maxDepth) {
    double fa = f(a), fb = f(b), fm = f(0.5 * (a + b));
    double whole = (b - a) / 6.0 * (fa + 4 * fm + fb);
    return simpson1D(f, a, b, fa, fm, fb, whole, eps, 0, minDepth, maxDepth);
}

}  // namespace

double adaptiveSimpson2D(const std::function<double(double, double)>& f, double x0, double y0,
                         double x1, double y1, double eps, int minDepth, int maxDepth) {
    auto inner = [&](double x) {
        return adaptiveSimpson([&](double y) { return f(x, y); }, y0, y1, eps, minDepth,
                               maxDepth);
    };
    return adaptiveSimpson(inner, x0, x1, eps, minDepth, maxDepth);
}

}  // namespace tessera::hypothesis
