#include "tessera/render/nori_tests/hypothesis.h"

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
                r.message = fmt::format("{} samples in a cell of expected frequency 0 (cell {})",
                                        obs[i], i);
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

}  // namespace tessera::hypothesis
