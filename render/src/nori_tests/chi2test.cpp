/* Plugin `chi2test` (test): Nori's chi-square test of BSDF sampling against the BSDF's pdf.
 *
 * Parameters:
 *   float   significanceLevel  overall level, Šidák-corrected over all cases (default 0.01)
 *   integer resolution         cells in cos(theta) over [-1, 1]; phi gets twice as many
 *                              (default 10)
 *   integer minExpFrequency    cells expecting fewer samples are pooled (default 5)
 *   integer sampleCount        samples per case (default resolution * 2 resolution * 5000)
 *   integer testCount          random incidence directions per BSDF, uniform over the upper
 *                              hemisphere (default 5)
 *   string  angles             Tessera extension: fixed incidence angles in degrees (theta
 *                              from the normal, phi = 0) tested in addition to the random ones
 *
 * For each case, sample() is drawn sampleCount times and the directions it returns (those
 * of nonzero weight) are histogrammed over (cos(theta), phi) cells; the expected count of a
 * cell is sampleCount times pdf() integrated over the cell by adaptive Simpson quadrature.
 */
#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <sstream>

#include "tessera/render/bsdfs/bsdf.h"
#include "tessera/render/core/sampler_rng.h"
#include "tessera/render/nori_tests/hypothesis.h"
#include "tessera/render/nori_tests/test.h"

namespace tessera {

class ChiSquareTest final : public Test {
    // Quadrature error allowed per cell, in expected samples: far below the Poisson noise
    // (sqrt(5) at the pooling threshold) that the statistic measures.
    static constexpr double kCountTolerance = 0.1;

public:
    explicit ChiSquareTest(const PropertyList& p) {
        significance_ = p.getFloat("significanceLevel", 0.01f);
        if (!(significance_ > 0 && significance_ < 1))
            p.fail("significanceLevel", "must lie in (0, 1)");
        cosThetaRes_ = p.getInteger("resolution", 10);
        if (cosThetaRes_ < 2 || cosThetaRes_ > 1000) p.fail("resolution", "must lie in [2, 1000]");
        phiRes_ = 2 * cosThetaRes_;
        minExpFrequency_ = p.getInteger("minExpFrequency", 5);
        if (minExpFrequency_ < 1) p.fail("minExpFrequency", "must be positive");
        sampleCount_ = p.getInteger("sampleCount", cosThetaRes_ * phiRes_ * 5000);
        if (sampleCount_ < 1) p.fail("sampleCount", "must be positive");
        testCount_ = p.getInteger("testCount", 5);
        if (testCount_ < 0) p.fail("testCount", "must not be negative");
        if (p.has("angles")) {
            std::string s = p.getString("angles");
            for (char& c : s)
                if (c == ',') c = ' ';
            std::istringstream in(s);
            std::string tok;
            while (in >> tok) {
                char* end = nullptr;
                float v = std::strtof(tok.c_str(), &end);
                if (end == tok.c_str() || *end || !std::isfinite(v))
                    p.fail("angles", "\"" + tok + "\" is not a number");
                angles_.push_back(v);
            }
        }
    }

    void addChild(std::shared_ptr<Object> c) override {
        if (c->objectType() == ObjectType::BSDF)
            bsdfs_.push_back(std::static_pointer_cast<BSDF>(c));
        else
            Object::addChild(c);
    }

    void activate() override {
        if (bsdfs_.empty()) throwSceneError(loc_, "a chi2test needs <bsdf> children");
        if (testCount_ + angles_.size() == 0)
            throwSceneError(loc_, "a chi2test with testCount 0 needs \"angles\"");
    }

    bool run(const TestRunOptions& opts, std::FILE* out) const override {
        int casesPerBsdf = testCount_ + int(angles_.size());
        int numTests = casesPerBsdf * int(bsdfs_.size());
        int total = 0, passed = 0;
        for (size_t bi = 0; bi < bsdfs_.size(); ++bi) {
            const BSDF& bsdf = *bsdfs_[bi];
            for (int l = 0; l < casesPerBsdf; ++l) {
                Vector3f wi;
                std::string how;
                if (l < testCount_) {
                    uint64_t key =
                        hashKey(opts.seed ^ 0xc2b2ae3d27d4eb4fULL, uint32_t(bi), uint32_t(l), 0);
                    float cosTheta = sampleDimension(key, 0);
                    float sinTheta = std::sqrt(std::max(0.0f, 1 - cosTheta * cosTheta));
                    float phi = 2 * kPi * sampleDimension(key, 1);
                    wi = Vector3f(std::cos(phi) * sinTheta, std::sin(phi) * sinTheta, cosTheta);
                    how = fmt::format("random wi, cos(theta) = {:.4f}", cosTheta);
                } else {
                    float theta = degToRad(angles_[size_t(l - testCount_)]);
                    wi = Vector3f(std::sin(theta), 0.0f, std::cos(theta));
                    how = fmt::format("theta_i = {} deg, cos(theta) = {:.4g}",
                                      angles_[size_t(l - testCount_)], wi.z);
                }
                auto res = runCase(bsdf, wi, opts.seed, uint32_t(bi), uint32_t(l), numTests);
                fmt::print(
                    out, "  [{}] {} ({}): chi^2 = {:.4g}, dof {}, p = {:.4g} (level {:.3g}){}\n",
                    res.passed ? "pass" : "FAIL", bsdf.toString(), how, res.statistic, res.dof,
                    res.pValue, res.alpha, res.message.empty() ? "" : "; " + res.message);
                std::fflush(out);
                ++total;
                passed += res.passed;
            }
        }
        fmt::print(
            out, "chi2test: {}/{} passed (significance {} over {} cases, Sidak level {:.3g})\n",
            passed, total, significance_, numTests, hypothesis::sidak(significance_, numTests));
        return passed == total;
    }

private:
    hypothesis::Result runCase(const BSDF& bsdf, const Vector3f& wi, uint64_t seed, uint32_t bi,
                               uint32_t l, int numTests) const {
        const int nCells = cosThetaRes_ * phiRes_;
        const long long chunk = 1 << 16;
        long long chunks = (sampleCount_ + chunk - 1) / chunk;
        std::vector<std::vector<double>> parts(static_cast<size_t>(chunks));
        tbb::parallel_for(0LL, chunks, [&](long long c) {
            std::vector<double>& h = parts[size_t(c)];
            h.assign(size_t(nCells), 0.0);
            long long a = c * chunk, b = std::min<long long>(sampleCount_, a + chunk);
            for (long long k = a; k < b; ++k) {
                uint64_t key = hashKey(seed, bi, l, uint64_t(k));
                Point2f s(sampleDimension(key, 0), sampleDimension(key, 1));
                BSDFQueryRecord r(wi);
                Color3f w = bsdf.sample(r, s);
                if (w.isZero()) continue;
                int ct = int(std::floor((r.wo.z * 0.5f + 0.5f) * float(cosThetaRes_)));
                ct = std::clamp(ct, 0, cosThetaRes_ - 1);
                float sp = std::atan2(r.wo.y, r.wo.x) * (0.5f * kInvPi);
                if (sp < 0) sp += 1;
                int ph = std::clamp(int(std::floor(sp * float(phiRes_))), 0, phiRes_ - 1);
                h[size_t(ct * phiRes_ + ph)] += 1;
            }
        });
        std::vector<double> obs(size_t(nCells), 0.0), exp(size_t(nCells), 0.0);
        for (auto& h : parts)
            for (int i = 0; i < nCells; ++i) obs[size_t(i)] += h[size_t(i)];

        tbb::parallel_for(0, nCells, [&](int cell) {
            int i = cell / phiRes_, j = cell % phiRes_;
            double c0 = -1.0 + i * 2.0 / cosThetaRes_, c1 = -1.0 + (i + 1) * 2.0 / cosThetaRes_;
            double p0 = j * 2.0 * M_PI / phiRes_, p1 = (j + 1) * 2.0 * M_PI / phiRes_;
            auto integrand = [&](double cosTheta, double phi) {
                double sinTheta = std::sqrt(std::max(0.0, 1 - cosTheta * cosTheta));
                Vector3f wo(float(sinTheta * std::cos(phi)), float(sinTheta * std::sin(phi)),
                            float(cosTheta));
                BSDFQueryRecord r(wi, wo, Measure::SolidAngle);
                return double(bsdf.pdf(r));
            };
            exp[size_t(cell)] =
                hypothesis::adaptiveSimpson2D(integrand, c0, p0, c1, p1,
                                              kCountTolerance / double(sampleCount_)) *
                double(sampleCount_);
        });
        return hypothesis::chi2Test(obs, exp, sampleCount_, double(minExpFrequency_), significance_,
                                    numTests);
    }

    float significance_;
    int cosThetaRes_, phiRes_, minExpFrequency_, testCount_;
    long long sampleCount_;
    std::vector<float> angles_;
    std::vector<std::shared_ptr<BSDF>> bsdfs_;
};

TESSERA_REGISTER_CLASS(ChiSquareTest, "chi2test");

}  // namespace tessera
