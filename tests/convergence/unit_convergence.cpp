// Unit tests of the convergence log, the report's curve analysis and the error estimator on
// synthetic data of known variance.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "tessera/convergence.h"
#include "tessera/error.h"
#include "tessera/job/job_image.h"
#include "tessera/weighted_tile.h"

using namespace tessera;

namespace {
std::string tmpPath(const std::string& name) {
    auto d =
        std::filesystem::temp_directory_path() / ("tessera-conv-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return (d / name).string();
}
}  // namespace

TEST(ConvergenceLog, RoundTrip) {
    std::string p = tmpPath("rt.csv");
    ConvergenceMeta m;
    m.scene = "cbox.xml";
    m.integrator = "direct_mis";
    m.label = "mis, 2 spp passes";
    m.reference = "ref.exr";
    m.referenceSelfRelMSE = 1.5e-6;
    std::vector<ConvergenceRecord> recs(3);
    for (size_t i = 0; i < recs.size(); ++i) {
        recs[i].pass = i;
        recs[i].seconds = 0.5 * double(i + 1);
        recs[i].cpuSeconds = 1.0 * double(i + 1);
        recs[i].spp = 2.0 * double(i + 1);
        recs[i].sppMin = 2.0 * double(i + 1);
        recs[i].samples = 1000 * (i + 1);
        recs[i].invalidSamples = i;
        recs[i].relMSE = 0.1 / double(i + 1);
        recs[i].mse = 0.2 / double(i + 1);
    }
    recs[0].estRelMSE = kNoValue;  // one pass: no estimate yet
    recs[1].estRelMSE = 0.051;
    recs[2].estRelMSE = 0.0333;
    recs[0].estReliable = 0;
    recs[1].estReliable = 0;
    recs[2].estReliable = 1;
    {
        ConvergenceLogWriter w(p, m);
        for (auto& r : recs) w.append(r);
    }
    ConvergenceLog log = readConvergenceLog(p);
    EXPECT_EQ(log.meta.scene, "cbox.xml");
    EXPECT_EQ(log.meta.integrator, "direct_mis");
    EXPECT_EQ(log.meta.label, "mis  2 spp passes");  // the separator is replaced
    EXPECT_EQ(log.meta.reference, "ref.exr");
    EXPECT_DOUBLE_EQ(log.meta.referenceSelfRelMSE, 1.5e-6);
    ASSERT_EQ(log.records.size(), 3u);
    for (size_t i = 0; i < recs.size(); ++i) {
        const auto &a = recs[i], &b = log.records[i];
        EXPECT_EQ(a.pass, b.pass);
        EXPECT_DOUBLE_EQ(a.seconds, b.seconds);
        EXPECT_DOUBLE_EQ(a.cpuSeconds, b.cpuSeconds);
        EXPECT_DOUBLE_EQ(a.spp, b.spp);
        EXPECT_EQ(a.samples, b.samples);
        EXPECT_EQ(a.invalidSamples, b.invalidSamples);
        EXPECT_NEAR(a.relMSE, b.relMSE, 1e-9 * a.relMSE);
        EXPECT_NEAR(a.mse, b.mse, 1e-9 * a.mse);
        EXPECT_EQ(hasValue(a.estRelMSE), hasValue(b.estRelMSE));
        if (hasValue(a.estRelMSE)) {
            EXPECT_NEAR(a.estRelMSE, b.estRelMSE, 1e-9);
        }
        EXPECT_EQ(a.estReliable, b.estReliable);
    }
}

// The reliability is the last column, after the ones readers knew before; a log without it
// reads as not known, a bad value is an error.
TEST(ConvergenceLog, EstimateReliableColumn) {
    const std::string header = convergenceCsvHeader();
    EXPECT_EQ(header.rfind(",est_reliable"), header.size() - 13) << header;
    EXPECT_EQ(header.rfind("curve,integrator,pass,seconds,cpu_seconds,spp,spp_min,samples,"
                           "est_relmse,relmse,mse,invalid_samples,",
                           0),
              0u)
        << header;
    ConvergenceMeta m;
    m.integrator = "path";
    ConvergenceRecord r;
    r.estRelMSE = 0.5;
    r.estReliable = 0;
    EXPECT_EQ(convergenceCsvLine(m, r).substr(convergenceCsvLine(m, r).size() - 2), ",0");
    r.estReliable = 1;
    EXPECT_EQ(convergenceCsvLine(m, r).back(), '1');

    std::string p = tmpPath("old.csv");
    {
        std::ofstream o(p);
        o << "# tessera convergence log v1\n"
          << "curve,integrator,pass,seconds,cpu_seconds,spp,spp_min,samples,est_relmse,relmse,"
             "mse,invalid_samples\n"
          << "a,a,0,1,1,1,1,10,0.5,,,0\n";
    }
    ConvergenceLog old = readConvergenceLog(p);
    ASSERT_EQ(old.records.size(), 1u);
    EXPECT_EQ(old.records[0].estReliable, -1);
    {
        std::ofstream o(p);
        o << "# tessera convergence log v1\n" << header << "\na,a,0,1,1,1,1,10,0.5,,,0,yes\n";
    }
    EXPECT_THROW(readConvergenceLog(p), Error);
}

TEST(ConvergenceLog, MalformedNamesFileAndLine) {
    std::string p = tmpPath("bad.csv");
    {
        std::ofstream o(p);
        o << "# tessera convergence log v1\n" << convergenceCsvHeader() << "\n";
        o << "a,a,0,1,1,1,1,10,,,,0,0\n";
        o << "a,a,1,oops,1,1,1,10,,,,0,0\n";
    }
    try {
        readConvergenceLog(p);
        FAIL() << "no error";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("bad.csv:4"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("seconds"), std::string::npos) << e.what();
    }
    {
        std::ofstream o(p);
        o << "x,y\n1,2\n";
    }
    EXPECT_THROW(readConvergenceLog(p), Error);
    EXPECT_THROW(readConvergenceLog(tmpPath("missing.csv")), Error);
}

TEST(CurveAnalysis, PowerLawSlopeInterpolationAndTimeToError) {
    // e = 0.1 / t exactly: slope −1, and log-log interpolation is exact on a power law.
    std::vector<CurvePoint> pts;
    for (double t : {1.0, 10.0, 1000.0}) pts.push_back({t, 0.1 / t});
    ASSERT_TRUE(fitLogLogSlope(pts));
    EXPECT_NEAR(*fitLogLogSlope(pts), -1.0, 1e-12);
    ASSERT_TRUE(errorAtTime(pts, 100.0));
    EXPECT_NEAR(*errorAtTime(pts, 100.0), 1e-3, 1e-15);
    EXPECT_NEAR(*errorAtTime(pts, 3.0), 0.1 / 3.0, 1e-12);
    EXPECT_FALSE(errorAtTime(pts, 0.5));
    EXPECT_FALSE(errorAtTime(pts, 2000.0));
    ASSERT_TRUE(timeToError(pts, 1e-3));
    EXPECT_NEAR(*timeToError(pts, 1e-3), 100.0, 1e-9);
    EXPECT_NEAR(*timeToError(pts, 0.5), 1.0, 0);  // already below at the first point
    EXPECT_FALSE(timeToError(pts, 1e-5));         // never reached
    // A slope −0.5 curve with noise-free points.
    std::vector<CurvePoint> q;
    for (double t : {2.0, 4.0, 8.0, 16.0}) q.push_back({t, 0.3 / std::sqrt(t)});
    EXPECT_NEAR(*fitLogLogSlope(q), -0.5, 1e-12);
    EXPECT_FALSE(fitLogLogSlope({q[0]}));
}

TEST(CurveAnalysis, PointsPreferTrueError) {
    ConvergenceLog log;
    ConvergenceRecord a, b;
    a.seconds = 1;
    a.estRelMSE = 0.2;
    a.relMSE = 0.1;
    b.seconds = 2;
    b.estRelMSE = 0.1;
    b.relMSE = 0.05;
    log.records = {a, b};
    bool used = false;
    auto p = curvePoints(log, &used);
    EXPECT_TRUE(used);
    ASSERT_EQ(p.size(), 2u);
    EXPECT_DOUBLE_EQ(p[0].error, 0.1);
    log.records[1].relMSE = kNoValue;
    p = curvePoints(log, &used);
    EXPECT_FALSE(used);
    EXPECT_DOUBLE_EQ(p[0].error, 0.2);
}

namespace {
// Synthetic passes: every pixel's pass value is mu + N(0, sigma² / W_k) with a random pass
// weight W_k, so the merged pixel has variance sigma² / Σ W_k exactly.
struct Synth {
    int w = 64, h = 64, tile = 32;
    std::vector<double> mu, sigma;  // per pixel (same in all channels)
};

void addPasses(const Synth& s, job::JobImage& est, int passes, std::mt19937_64& rng,
               std::vector<double>& totalW, bool unequal) {
    std::normal_distribution<double> n01;
    std::uniform_real_distribution<double> u(0.5, 1.5);
    for (int k = 0; k < passes; ++k)
        for (int ty = 0; ty < s.h; ty += s.tile)
            for (int tx = 0; tx < s.w; tx += s.tile) {
                WeightedTile t;
                t.allocate(Rect{tx, ty, tx + s.tile, ty + s.tile}, 0, s.w, s.h);
                // Passes of different sizes (e.g. adaptive rounds) carry different weight.
                double scale = unequal ? (k % 2 ? 4.0 : 1.0) : 1.0;
                for (int y = ty; y < ty + s.tile; ++y)
                    for (int x = tx; x < tx + s.tile; ++x) {
                        size_t i = size_t(y) * s.w + x;
                        double W = scale * u(rng);
                        totalW[i] += W;
                        float* p = &t.rgbw[t.index(x, y) * 4];
                        for (int c = 0; c < 3; ++c)
                            p[c] = float(W * (s.mu[i] + s.sigma[i] / std::sqrt(W) * n01(rng)));
                        p[3] = float(W);
                        t.count[t.index(x, y)] = 1;
                    }
                est.add(t);
            }
}

double expectedRelMSE(const Synth& s, const std::vector<double>& W, const Rect& r) {
    double e = 0;
    for (int y = r.y0; y < r.y1; ++y)
        for (int x = r.x0; x < r.x1; ++x) {
            size_t i = size_t(y) * s.w + x;
            e += s.sigma[i] * s.sigma[i] / W[i] / (s.mu[i] * s.mu[i] + 0.01);
        }
    return e / double(r.area());
}
}  // namespace

TEST(ErrorEstimator, SyntheticKnownVariance) {
    for (bool unequal : {false, true}) {
        Synth s;
        s.mu.resize(size_t(s.w) * s.h);
        s.sigma.resize(s.mu.size());
        for (int y = 0; y < s.h; ++y)
            for (int x = 0; x < s.w; ++x) {
                size_t i = size_t(y) * s.w + x;
                s.mu[i] = 0.1 + 0.01 * x;  // from dark (the 0.01 term matters) to bright
                // Tiles differ in noise by 3x so that tileRelMSE must tell them apart.
                s.sigma[i] = (x < 32 ? 0.04 : 0.12) * (1 + 0.005 * y);
            }
        job::JobImage est(s.w, s.h);
        std::mt19937_64 rng(12345);
        std::vector<double> W(s.mu.size(), 0.0);
        addPasses(s, est, 1, rng, W, unequal);
        EXPECT_TRUE(std::isnan(est.estimatedRelMSE())) << "one pass gives no estimate";
        addPasses(s, est, 15, rng, W, unequal);
        EXPECT_EQ(est.minPasses(Rect{0, 0, 64, 64}), 16u);
        // 4096 pixels x 3 channels x 15 degrees of freedom: the relative standard deviation
        // of the image estimate is ~0.4% (~0.7% per tile), so ±4% (±5% per tile) are
        // >5-sigma bounds. The denominator's bias terms are O(var / (mu² + 0.01)) < 1% here.
        double want = expectedRelMSE(s, W, Rect{0, 0, 64, 64});
        EXPECT_NEAR(est.estimatedRelMSE() / want, 1.0, 0.04) << "unequal=" << unequal;
        for (Rect r : {Rect{0, 0, 32, 32}, Rect{32, 0, 64, 32}, Rect{0, 32, 32, 64}}) {
            double wt = expectedRelMSE(s, W, r);
            EXPECT_NEAR(est.tileRelMSE(r) / wt, 1.0, 0.05) << r.x0 << "," << r.y0;
        }
        // The merge is the plain weighted mean.
        Image img = est.resolve();
        EXPECT_NEAR(img.at(5, 5)[1], s.mu[5 * 64 + 5], 0.05);
    }
}

// regionEstimate is the four region queries at once: the same values to the last bit, before
// there is an estimate, before and after the halves are cross-fitted.
TEST(ErrorEstimator, RegionEstimateIsTheSingleQueries) {
    Synth s;
    s.mu.assign(size_t(s.w) * s.h, 0.3);
    s.sigma.assign(s.mu.size(), 0.1);
    for (size_t i = 0; i < s.mu.size(); ++i) s.mu[i] += 0.002 * double(i % 97);
    job::JobImage est(s.w, s.h);
    std::mt19937_64 rng(7);
    std::vector<double> W(s.mu.size(), 0.0);
    auto same = [](double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; };
    for (int passes : {1, 3, 12, 64}) {
        addPasses(s, est, passes, rng, W, true);
        for (Rect r :
             {Rect{0, 0, 64, 64}, Rect{0, 0, 32, 32}, Rect{40, 8, 64, 20}, Rect{60, 60, 90, 90}}) {
            const ErrorEstimator::RegionEstimate e = est.regionEstimate(r);
            const auto [a, b] = est.halfRelMSE(r);
            EXPECT_TRUE(same(e.relMSE, est.tileRelMSE(r))) << e.relMSE;
            EXPECT_TRUE(same(e.halves.first, a) && same(e.halves.second, b));
            EXPECT_TRUE(same(e.own, est.ownRelMSE(r)));
            EXPECT_EQ(e.crossFitted, est.crossFitted(r));
            EXPECT_EQ(e.reliability(),
                      ErrorEstimator::reliabilityOf(a, b, est.ownRelMSE(r), est.crossFitted(r)));
        }
    }
}

TEST(ErrorEstimator, ConstantImageHasNoError) {
    job::JobImage est(8, 8);
    for (int k = 0; k < 4; ++k) {
        WeightedTile t;
        t.allocate(Rect{0, 0, 8, 8}, 0, 8, 8);
        for (size_t i = 0; i < t.pixelCount(); ++i) {
            for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = 0.3f * float(k + 1);
            t.rgbw[i * 4 + 3] = float(k + 1);
        }
        est.add(t);
    }
    EXPECT_NEAR(est.estimatedRelMSE(), 0.0, 1e-12);
}

TEST(ErrorEstimator, RejectsForeignTiles) {
    job::JobImage est(8, 8);
    WeightedTile t;
    t.allocate(Rect{0, 0, 4, 4}, 0, 16, 16);
    EXPECT_THROW(est.add(t), Error);
}

TEST(ErrorEstimator, TilesAtDifferentSampleCountsResolveAsUniform) {
    // Two 2x2 tiles side by side with a 1-pixel border; every sample of tile A has radiance
    // 1, of tile B radiance 3; per sample, weight 1 on its own pixel and 0.5 on the pixel
    // across the tile edge. Uniformly, the edge pixel of A is (1·1 + 0.5·3) / 1.5 whatever
    // the spp; with B at 4x A's samples the plain merge drifts towards 3, the estimator's
    // density-normalised image must not.
    auto pass = [](int tx, float L, uint64_t b, uint64_t e) {
        WeightedTile t;
        t.allocate(Rect{tx, 0, tx + 2, 2}, 1, 4, 2);
        t.sampleBegin = b;
        t.sampleEnd = e;
        float n = float(e - b);
        for (int y = 0; y < 2; ++y)
            for (int x = t.region.x0; x < t.region.x1; ++x) {
                float w = t.tile.contains(x, y) ? 1.0f : 0.5f;
                float* p = &t.rgbw[t.index(x, y) * 4];
                for (int c = 0; c < 3; ++c) p[c] = n * w * L;
                p[3] = n * w;
            }
        return t;
    };
    job::JobImage est(4, 2);
    est.add(pass(0, 1.0f, 0, 1));
    for (uint64_t k = 0; k < 4; ++k) est.add(pass(2, 3.0f, k, k + 1));
    Image img = est.resolve();
    EXPECT_NEAR(img.at(1, 0)[0], (1.0 + 0.5 * 3.0) / 1.5, 1e-6);  // A's edge pixel
    EXPECT_NEAR(img.at(2, 0)[0], (3.0 + 0.5 * 1.0) / 1.5, 1e-6);  // B's edge pixel
    EXPECT_NEAR(img.at(0, 0)[0], 1.0, 1e-6);
    Image plain = est.accumulator().resolve();
    EXPECT_NEAR(plain.at(1, 0)[0], (1.0 + 0.5 * 4 * 3.0) / 3.0, 1e-6);
}

namespace {
// Passes of one sample each from a sampler whose blocks of R samples are one randomisation:
// inside block k the four passes of a pixel are mu + g_k + a, + a, − a, − a (they cancel
// over the block, as a stratified sample's deviations do), g_k ~ N(0, sigma²) independent
// per block. The
// merged pixel after K blocks is mu + mean(g), of variance sigma² / K; taken as independent
// passes the ±a would make the estimate ~(a/sigma)² too high.
// `label` is the replicate the tiles say they have (the true one unless a test lies).
void addReplicatedPasses(job::JobImage& est, int w, int h, uint64_t replicate, int blocks,
                         double mu, double sigma, double a, std::mt19937_64& rng,
                         uint64_t label = 0) {
    std::normal_distribution<double> n01;
    std::vector<double> g(size_t(w) * h);
    for (int k = 0; k < blocks; ++k) {
        for (double& v : g) v = sigma * n01(rng);
        for (uint64_t j = 0; j < replicate; ++j) {
            WeightedTile t;
            t.allocate(Rect{0, 0, w, h}, 0, w, h);
            t.sampleBegin = uint64_t(k) * replicate + j;
            t.sampleEnd = t.sampleBegin + 1;
            t.replicate = label ? label : replicate;
            const double d = ((j / 2) % 2 ? -a : a);  // + + − −: cancels over a block
            for (size_t i = 0; i < t.pixelCount(); ++i) {
                for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = float(mu + g[i] + d);
                t.rgbw[i * 4 + 3] = 1.0f;
                t.count[i] = 1;
            }
            est.add(t);
        }
    }
}
}  // namespace

TEST(ErrorEstimator, PassesInsideOneReplicateAreOneGroup) {
    const int w = 32, h = 32, blocks = 16;
    const double mu = 0.5, sigma = 0.05, a = 0.3;
    job::JobImage est(w, h);
    std::mt19937_64 rng(99);
    addReplicatedPasses(est, w, h, 4, blocks, mu, sigma, a, rng);
    EXPECT_EQ(est.passes(3, 3), uint32_t(4 * blocks));
    EXPECT_EQ(est.groups(3, 3), uint32_t(blocks));
    // 1024 pixels x 3 channels (equal across channels here: 1024 independent values) x
    // ~7 degrees of freedom per half: the image estimate's relative standard deviation is
    // ~2%, so ±10% is a 5-sigma bound.
    const double want = sigma * sigma / blocks / (mu * mu + 0.01);
    EXPECT_NEAR(est.estimatedRelMSE() / want, 1.0, 0.1);
    EXPECT_TRUE(est.reliable());

    // The same passes labelled replicate 1 (every pass independent) overstate the error.
    job::JobImage naive(w, h);
    std::mt19937_64 rng2(99);
    addReplicatedPasses(naive, w, h, 4, blocks, mu, sigma, a, rng2, 1);
    EXPECT_GT(naive.estimatedRelMSE(), 5 * want);
}

namespace {

// Pass k of one sample per pixel (replicate 1), pixel i of value(i) in every channel.
template <class Value>
void addOneSamplePass(job::JobImage& e, int w, int h, uint64_t k, Value&& value) {
    WeightedTile t;
    t.allocate(Rect{0, 0, w, h}, 0, w, h);
    t.sampleBegin = k;
    t.sampleEnd = k + 1;
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        const double v = value(i);
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = float(v);
        t.rgbw[i * 4 + 3] = 1.0f;
        t.count[i] = 1;
    }
    e.add(t);
}

// The same of a smooth image, 0.5 + N(0, 0.05), plus `spike` at pixel 7.
void addGaussianPass(job::JobImage& e, int w, int h, uint64_t k, std::mt19937_64& rng,
                     double spike) {
    std::normal_distribution<double> n01;
    addOneSamplePass(e, w, h, k,
                     [&](size_t i) { return 0.5 + 0.05 * n01(rng) + (i == 7 ? spike : 0.0); });
}

}  // namespace

TEST(ErrorEstimator, TooFewGroupsOrDisagreeingHalvesAreNotReliable) {
    const int w = 16, h = 16;
    job::JobImage est(w, h);
    std::mt19937_64 rng(5);
    // Three blocks of 4: an estimate (from the pixels' own means) but not 2 groups per half.
    addReplicatedPasses(est, w, h, 4, 3, 0.5, 0.05, 0.3, rng);
    EXPECT_FALSE(std::isnan(est.estimatedRelMSE()));
    EXPECT_FALSE(est.reliable());

    // Gaussian passes of one sample each (replicate 1): 16 groups, halves agree.
    job::JobImage g(w, h);
    auto pass = [&](job::JobImage& e, uint64_t k, double spike) {
        addGaussianPass(e, w, h, k, rng, spike);
    };
    for (uint64_t k = 0; k < 16; ++k) pass(g, k, 0.0);
    EXPECT_TRUE(g.reliable());
    // One rare bright sample (a caustic path) in one half only: the halves disagree.
    job::JobImage s(w, h);
    for (uint64_t k = 0; k < 16; ++k) pass(s, k, k == 6 ? 200.0 : 0.0);
    auto [ha, hb] = s.halfRelMSE(Rect{0, 0, w, h});
    EXPECT_GT(std::max(ha, hb), 3 * std::min(ha, hb));
    EXPECT_FALSE(s.reliable());
}

TEST(ErrorEstimator, ReliabilitySaysWhy) {
    using R = ErrorEstimator::Reliability;
    const int w = 16, h = 16;
    const Rect all{0, 0, w, h};
    std::mt19937_64 rng(5);
    // Passes of one sample each (replicate 1); `spike` is added to pixel 7 of one pass.
    auto pass = [&](job::JobImage& e, uint64_t k, double spike) {
        addGaussianPass(e, w, h, k, rng, spike);
    };
    job::JobImage g(w, h);
    EXPECT_EQ(g.reliability(), R::TooFewGroups) << "nothing added";
    // 1 to 3 passes: 1 group per half at most (2 passes already give an estimate).
    for (uint64_t k = 0; k < 3; ++k) {
        pass(g, k, 0.0);
        EXPECT_EQ(g.reliability(), R::TooFewGroups) << k + 1 << " passes";
        EXPECT_FALSE(g.reliable());
    }
    EXPECT_FALSE(std::isnan(g.estimatedRelMSE()));
    for (uint64_t k = 3; k < 16; ++k) pass(g, k, 0.0);
    EXPECT_EQ(g.reliability(), R::Reliable);
    EXPECT_TRUE(g.reliable());
    // Asking changes no estimate.
    const double before = g.estimatedRelMSE();
    (void)g.reliability(Rect{0, 0, 8, 8});
    EXPECT_EQ(g.estimatedRelMSE(), before);

    job::JobImage s(w, h);
    for (uint64_t k = 0; k < 16; ++k) pass(s, k, k == 6 ? 200.0 : 0.0);
    EXPECT_EQ(s.reliability(), R::HalvesDisagree);
    EXPECT_FALSE(s.reliable());
    // Per rectangle: the spike's tile disagrees, the others hold; reliable() agrees always.
    for (Rect r : {Rect{0, 0, 8, 8}, Rect{8, 0, 16, 8}, Rect{0, 8, 8, 16}, all}) {
        EXPECT_EQ(s.reliability(r) == R::Reliable, s.reliable(r)) << r.x0 << "," << r.y0;
        auto [a, b] = s.halfRelMSE(r);
        EXPECT_EQ(ErrorEstimator::reliabilityOf(a, b, s.ownRelMSE(r), s.crossFitted(r)),
                  s.reliability(r));
    }
    EXPECT_EQ(s.reliability(Rect{0, 0, 8, 8}), R::HalvesDisagree);
    EXPECT_EQ(s.reliability(Rect{8, 8, 16, 16}), R::Reliable);

    EXPECT_EQ(ErrorEstimator::reliabilityOf(std::nan(""), 1.0, 1.0, true), R::TooFewGroups);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 1.05, true), R::Reliable);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 2.0, 1.5, true), R::HalvesDisagree);
    // The own-mean estimate against the halves': within 2x before 32 samples per half (it is
    // the one shown), within 3x after.
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 0.6, false), R::Reliable);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 0.5, false), R::TooFewGroups);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 2.2, false), R::TooFewGroups);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 0.4, true), R::Reliable);
    EXPECT_EQ(ErrorEstimator::reliabilityOf(1.0, 1.1, 0.3, true), R::HalvesDisagree);
    EXPECT_STREQ(reliabilityNote(R::Reliable), "");
    EXPECT_NE(std::string(reliabilityNote(R::TooFewGroups)).find("too few"), std::string::npos);
    EXPECT_NE(std::string(reliabilityNote(R::HalvesDisagree)).find("disagree"), std::string::npos);
}

// Two replicates of 32 samples, one per half (sobol's first 64 samples): no half has two
// groups, so each pixel's spread is divided by its neighbours' means. On a smooth image of
// known noise that estimate is near the truth and trusted; with rare bright samples the
// pixels' own means disagree with it and it is not.
void addReplicatePass(job::JobImage& e, int w, int h, uint64_t block,
                      const std::function<double(size_t)>& sample) {
    WeightedTile t;
    t.allocate(Rect{0, 0, w, h}, 0, w, h);
    t.sampleBegin = block * 32;
    t.sampleEnd = t.sampleBegin + 32;
    t.replicate = 32;
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        double sum = 0;
        for (int k = 0; k < 32; ++k) sum += sample(i);
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = float(sum);
        t.rgbw[i * 4 + 3] = 32.0f;
        t.count[i] = 32;
    }
    e.add(t);
}

TEST(ErrorEstimator, TwoReplicatesTakeTheirNeighboursMeans) {
    using R = ErrorEstimator::Reliability;
    const int w = 32, h = 32;
    std::mt19937_64 rng(5);
    std::normal_distribution<double> n01;
    job::JobImage smooth(w, h);
    const double mu = 0.4, sigma = 0.3;
    for (uint64_t b = 0; b < 2; ++b)
        addReplicatePass(smooth, w, h, b, [&](size_t) { return mu + sigma * n01(rng); });
    const Rect all{0, 0, w, h};
    EXPECT_TRUE(std::isnan(smooth.halfRelMSE(all).first));  // one group per half
    const double truth = sigma * sigma / 64 / (mu * mu + 0.01);
    std::printf("two replicates, smooth: estimate %.4g, true %.4g\n", smooth.estimatedRelMSE(),
                truth);
    EXPECT_NEAR(smooth.estimatedRelMSE() / truth, 1.0, 0.1);
    EXPECT_EQ(smooth.reliability(), R::Reliable);

    job::JobImage heavy(w, h);
    std::uniform_real_distribution<double> u01;
    for (uint64_t b = 0; b < 2; ++b)
        addReplicatePass(heavy, w, h, b,
                         [&](size_t) { return 0.05 + (u01(rng) < 0.002 ? 200.0 : 0.0); });
    std::printf("two replicates, rare bright samples: estimate %.4g, own %.4g\n",
                heavy.estimatedRelMSE(), heavy.ownRelMSE(all));
    EXPECT_EQ(heavy.reliability(), R::HalvesDisagree);
    EXPECT_FALSE(heavy.reliable());
}

// Heavy tails at few samples: a dim image with rare bright samples (a caustic). A pixel's own
// mean misses what it has not caught yet, and each half's mean as the other's denominator
// overstates the error by far: the two disagree, so the estimate is not trusted (their
// halves alone agree here).
TEST(ErrorEstimator, FewSamplesOfHeavyTailsAreNotReliable) {
    using R = ErrorEstimator::Reliability;
    const int w = 16, h = 16;
    const double p = 0.05, base = 0.05, bright = 20;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u01;
    job::JobImage e(w, h);
    double mean = base + p * bright, var = p * (1 - p) * bright * bright;
    for (uint64_t k = 0; k < 16; ++k)
        addOneSamplePass(e, w, h, k, [&](size_t) { return base + (u01(rng) < p ? bright : 0.0); });
    const double truth = var / 16 / (mean * mean + 0.01);
    auto [a, b] = e.halfRelMSE(Rect{0, 0, w, h});
    std::printf("heavy tails, 16 samples: shown %.3g, cross-fitted halves %.3g %.3g, true %.3g\n",
                e.estimatedRelMSE(), a, b, truth);
    EXPECT_LE(std::abs(a - b), 0.2 * (a + b));
    EXPECT_FALSE(e.crossFitted(Rect{0, 0, w, h}));
    EXPECT_EQ(e.reliability(), R::TooFewGroups);
    EXPECT_FALSE(e.reliable());
}

// The same from 32 samples per half on: rarer bright samples, which most pixels have not
// caught yet at 128 samples. The cross-fitted halves, shown now, agree with each other but
// not with the pixels' own means: a few rare samples carry the image.
TEST(ErrorEstimator, ManySamplesOfRareBrightOnesAreNotReliable) {
    using R = ErrorEstimator::Reliability;
    const int w = 16, h = 16;
    const double p = 0.002, base = 0.05, bright = 200;
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> u01;
    job::JobImage e(w, h);
    for (uint64_t k = 0; k < 128; ++k)
        addOneSamplePass(e, w, h, k, [&](size_t) { return base + (u01(rng) < p ? bright : 0.0); });
    const Rect all{0, 0, w, h};
    auto [a, b] = e.halfRelMSE(all);
    std::printf("rare bright samples, 128 samples: own %.3g, cross-fitted halves %.3g %.3g\n",
                e.ownRelMSE(all), a, b);
    ASSERT_TRUE(e.crossFitted(all));
    EXPECT_LE(std::abs(a - b), 0.2 * (a + b));  // the halves alone would pass
    EXPECT_EQ(e.reliability(), R::HalvesDisagree);
    // A smooth image at the same count is reliable.
    job::JobImage g(w, h);
    for (uint64_t k = 0; k < 128; ++k) addGaussianPass(g, w, h, k, rng, 0.0);
    EXPECT_EQ(g.reliability(), R::Reliable);
}

TEST(ErrorEstimator, SaveLoadKeepsOpenReplicates) {
    // Half a replicate, saved and loaded, then the rest: the same state as without the save.
    const int w = 8, h = 8;
    auto fill = [&](job::JobImage& e, uint64_t from, uint64_t to) {
        std::mt19937_64 rng(1);
        std::normal_distribution<double> n01;
        for (uint64_t k = 0; k < to; ++k) {
            WeightedTile t;
            t.allocate(Rect{0, 0, w, h}, 0, w, h);
            t.sampleBegin = k;
            t.sampleEnd = k + 1;
            t.replicate = 8;
            for (size_t i = 0; i < t.pixelCount(); ++i) {
                double v = 0.5 + 0.1 * n01(rng);
                for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = float(v);
                t.rgbw[i * 4 + 3] = 1.0f;
                t.count[i] = 1;
            }
            if (k >= from) e.add(t);
        }
    };
    job::JobImage whole(w, h), first(w, h), second;
    fill(whole, 0, 36);
    fill(first, 0, 20);  // blocks 0 and 1 complete, block 2 half
    second.load(first.save());
    fill(second, 20, 36);
    EXPECT_EQ(second.groups(2, 2), whole.groups(2, 2));
    EXPECT_EQ(second.groups(2, 2), 5u);
    EXPECT_DOUBLE_EQ(second.estimatedRelMSE(), whole.estimatedRelMSE());
}

TEST(WeightedTileExr, ReplicateRoundTripsAndIsChecked) {
    WeightedTile t;
    t.allocate(Rect{0, 0, 2, 2}, 0, 2, 2);
    t.sampleEnd = 4;
    for (uint64_t r : {uint64_t(0), uint64_t(1), uint64_t(32)}) {
        t.replicate = r;
        EXPECT_EQ(decodeTileExr(encodeTileExr(t)).replicate, r);
    }
    job::JobImage est(2, 2);
    t.replicate = 3;
    EXPECT_THROW(est.add(t), Error);
}
