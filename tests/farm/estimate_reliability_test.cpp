// A job's error estimate always comes with whether it can be trusted, from the coordinator's
// own estimator: too few independent passes at first, reliable once enough passes of a smooth
// image agree, "halves disagree" when one rare bright sample carries it. In the job's info,
// its events, its JSON, its convergence log, and across a restart.
#include <random>
#include <sstream>

#include "hostile_fixture.h"
#include "tessera/farm/json.h"

namespace tessera::coord::testing {
namespace {

class EstimateReliabilityTest : public HostileTest {
protected:
    // An honest worker's result of the unit: every own pixel 0.5 + N(0, 0.1) per sample (a
    // smooth image), plus `spike` at pixel (3, 3) when the unit covers it.
    WeightedTile noisyTile(const v1::WorkUnit& u, double spike = 0) {
        // The fixture's jobs say their filter's border: an honest result has that one.
        return tileFor(u, 0.5f, spec().filter().border(), [&](WeightedTile& t) {
            std::normal_distribution<double> n01;
            const float n = float(u.sample_end() - u.sample_begin());
            for (int y = t.tile.y0; y < t.tile.y1; ++y)
                for (int x = t.tile.x0; x < t.tile.x1; ++x) {
                    double v = 0.5 + 0.1 * n01(rng_) / std::sqrt(double(n));
                    if (x == 3 && y == 3) v += spike;
                    for (int c = 0; c < 3; ++c) t.rgbw[t.index(x, y) * 4 + c] = float(v) * n;
                }
        });
    }
    // Leases and merges units until `passes` passes are whole (or none is left); `spike` goes
    // into pass `spikePass`.
    void renderPasses(const std::string& w, const std::string& id, uint32_t passes,
                      double spike = 0, uint32_t spikePass = 0) {
        v1::LeaseWorkReply l;
        while (job(id).passes_done() < passes && lease(w, &l)) {
            const double s = l.unit().pass() == spikePass ? spike : 0.0;
            ASSERT_TRUE(complete(w, l, noisyTile(l.unit(), s)).merged());
        }
    }
    // The est_reliable column of the job's convergence log, a value per row.
    std::vector<std::string> logColumn(const std::string& id, const std::string& name) {
        v1::GetConvergenceLogRequest r;
        r.set_job_id(id);
        v1::GetConvergenceLogReply rep;
        auto c = ctx();
        EXPECT_TRUE(client_->GetConvergenceLog(c.get(), r, &rep).ok());
        std::istringstream in(rep.csv());
        std::string line;
        int col = -1;
        std::vector<std::string> out;
        while (std::getline(in, line)) {
            if (line.empty() || line[0] == '#') continue;
            std::vector<std::string> f;
            std::istringstream ls(line);
            for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
            if (!line.empty() && line.back() == ',') f.emplace_back();
            if (col < 0) {
                for (size_t i = 0; i < f.size(); ++i)
                    if (f[i] == name) col = int(i);
                EXPECT_GE(col, 0) << "no column " << name << " in " << line;
                if (col < 0) return out;
                continue;
            }
            out.push_back(size_t(col) < f.size() ? f[size_t(col)] : "?");
        }
        return out;
    }
    std::mt19937_64 rng_{11};
};

TEST_F(EstimateReliabilityTest, TooFewPassesFirstThenReliable) {
    start();
    const std::string id = submitOk(spec(16));
    const std::string w = registerWorker("w");
    // No estimate yet, and saying why.
    EXPECT_EQ(job(id).error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES);
    renderPasses(w, id, 1);
    v1::JobInfo j = job(id);
    EXPECT_LT(j.error_estimate(), 0);
    EXPECT_EQ(j.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES);
    nlohmann::json o = farm::jobJson(j);
    EXPECT_TRUE(o.at("error_estimate").is_null());
    EXPECT_EQ(o.at("estimate_reliable"), false);
    EXPECT_NE(o.at("estimate_note").get<std::string>().find("too few"), std::string::npos) << o;
    // Two passes give an estimate, but one group per half: not trusted yet.
    renderPasses(w, id, 2);
    j = job(id);
    EXPECT_GT(j.error_estimate(), 0);
    EXPECT_EQ(j.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES);
    o = farm::jobJson(j);
    EXPECT_EQ(o.at("estimate_reliable"), false);
    EXPECT_NE(o.at("estimate_note").get<std::string>().find("passes"), std::string::npos) << o;
    // Enough passes of a smooth image: the halves agree.
    renderPasses(w, id, 8);
    j = job(id);
    EXPECT_EQ(j.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);
    o = farm::jobJson(j);
    EXPECT_EQ(o.at("estimate_reliable"), true);
    EXPECT_TRUE(o.at("estimate_note").is_null()) << o;

    // A restart mid-job (as kill -9: the journal is replayed) recomputes it.
    stop();
    start();
    EXPECT_EQ(job(id).error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);
    const std::string w2 = registerWorker("w2");
    renderPasses(w2, id, 16);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(job(id).error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);

    // Every log row says it: 0 while too few passes, 1 at the end.
    const std::vector<std::string> rel = logColumn(id, "est_reliable");
    const std::vector<std::string> est = logColumn(id, "est_relmse");
    ASSERT_GE(rel.size(), 4u);
    ASSERT_EQ(rel.size(), est.size());
    for (size_t i = 0; i < rel.size(); ++i) {
        EXPECT_TRUE(rel[i] == "0" || rel[i] == "1") << "row " << i << ": '" << rel[i] << "'";
        if (est[i].empty()) {
            EXPECT_EQ(rel[i], "0") << "row " << i;
        }
    }
    EXPECT_EQ(rel.front(), "0");
    EXPECT_EQ(rel.back(), "1");

    // An ended job keeps it (its record, not its buffers, after a restart).
    stop();
    start();
    EXPECT_EQ(job(id).error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);
}

TEST_F(EstimateReliabilityTest, ARareBrightSampleMakesTheHalvesDisagree) {
    start();
    const std::string id = submitOk(spec(16));
    const std::string w = registerWorker("w");
    renderPasses(w, id, 16, /*spike=*/500.0, /*spikePass=*/5);
    const v1::JobInfo j = job(id);
    ASSERT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_GT(j.error_estimate(), 0);
    EXPECT_EQ(j.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_HALVES_DISAGREE);
    const nlohmann::json o = farm::jobJson(j);
    EXPECT_EQ(o.at("estimate_reliable"), false);
    EXPECT_NE(o.at("estimate_note").get<std::string>().find("disagree"), std::string::npos) << o;
}

TEST_F(EstimateReliabilityTest, EventsCarryIt) {
    start();
    const std::string id = submitOk(spec(8));
    const std::string w = registerWorker("w");
    renderPasses(w, id, 8);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    v1::WatchJobRequest r;
    r.set_job_id(id);
    auto c = ctx();
    auto reader = client_->WatchJob(c.get(), r);
    v1::WatchJobReply e, lastUnit;
    int units = 0;
    while (reader->Read(&e)) {
        if (e.kind() != v1::EVENT_KIND_UNIT_DONE) continue;
        ++units;
        if (e.error_estimate() < 0) {
            EXPECT_EQ(e.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES);
        }
        lastUnit = e;
    }
    EXPECT_TRUE(reader->Finish().ok());
    EXPECT_EQ(units, 16);
    EXPECT_EQ(lastUnit.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);
    EXPECT_EQ(farm::eventJson(lastUnit, job(id)).at("estimate_reliable"), true);
}

TEST_F(EstimateReliabilityTest, ATargetErrorJobSaysItToo) {
    start();
    v1::JobSpec s = spec(32);
    s.set_target_error(1e-6);  // not reached: it runs to its cap
    const std::string id = submitOk(s);
    const std::string w = registerWorker("w");
    renderPasses(w, id, 2);
    EXPECT_EQ(job(id).error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES);
    v1::LeaseWorkReply l;
    while (lease(w, &l)) ASSERT_TRUE(complete(w, l, noisyTile(l.unit())).merged());
    const v1::JobInfo j = job(id);
    ASSERT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_GT(j.error_estimate(), 0);
    EXPECT_EQ(j.error_estimate_reliability(), v1::ESTIMATE_RELIABILITY_RELIABLE);
}

}  // namespace
}  // namespace tessera::coord::testing
