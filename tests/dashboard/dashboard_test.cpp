// The coordinator's dashboard side in-process (label unit): the Coordinator methods the HTTP
// API reads (re-prioritising, per-tile statistics, the convergence series, blocklists,
// metrics counters), the Prometheus text format, and the HTTP server's routing and its one
// access check, with synthetic tiles (no renderer).
#include <gtest/gtest.h>
#include <httplib.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "coordinator_fixture.h"
#include "http_server.h"
#include "tessera/digest.h"
#include "tessera/error.h"
#include "tessera/weighted_tile.h"

using namespace tessera;
using namespace tessera::coord;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

// The farm tests' in-process coordinator, workers and constant-valued tiles.
class DashboardTest : public tessera::coord::testing::CoordinatorTest {
protected:
    void fail(const std::string& w, const v1::LeaseWorkReply& l) {
        CoordinatorTest::fail(w, l, "broken");
    }
};

// Parses Prometheus text exposition 0.0.4 strictly enough to catch format slips: every
// sample's metric has HELP and TYPE lines before it, names and labels are well formed,
// values are numbers, counters end in _total. Returns "name{labels}" -> value.
std::map<std::string, double> parsePrometheus(const std::string& text) {
    static const std::regex help(R"(# HELP ([a-zA-Z_:][a-zA-Z0-9_:]*) .+)");
    static const std::regex type(R"(# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge))");
    static const std::regex sample(
        R"(([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[a-zA-Z_][a-zA-Z0-9_]*="[^"\\]*"\})? (-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?))");
    std::map<std::string, double> out;
    std::set<std::string> helped;
    std::map<std::string, std::string> typed;
    std::istringstream in(text);
    std::string line;
    EXPECT_FALSE(text.empty());
    EXPECT_EQ(text.back(), '\n') << "the exposition must end with a newline";
    while (std::getline(in, line)) {
        std::smatch m;
        if (std::regex_match(line, m, help)) {
            EXPECT_TRUE(helped.insert(m[1]).second) << "second HELP for " << m[1];
        } else if (std::regex_match(line, m, type)) {
            EXPECT_TRUE(helped.count(m[1])) << "TYPE before HELP for " << m[1];
            EXPECT_TRUE(typed.emplace(m[1], m[2]).second) << "second TYPE for " << m[1];
            if (m[2] == "counter") {
                const std::string n = m[1];
                EXPECT_TRUE(n.size() > 6 && n.substr(n.size() - 6) == "_total") << n;
            }
        } else if (std::regex_match(line, m, sample)) {
            EXPECT_TRUE(typed.count(m[1])) << "sample before TYPE: " << line;
            EXPECT_TRUE(out.emplace(std::string(m[1]) + std::string(m[2]), std::stod(m[3])).second)
                << "duplicate sample " << line;
        } else {
            ADD_FAILURE() << "not a Prometheus line: '" << line << "'";
        }
    }
    return out;
}

TEST(PrometheusText, ParsesAndHoldsEveryMetric) {
    Coordinator::Metrics m;
    m.jobsByState[v1::JOB_STATE_RUNNING] = 2;
    m.unitsDone = 7;
    m.mergeSeconds = 0.25;
    auto p = parsePrometheus(prometheusText(m));
    EXPECT_EQ(p.at("tessera_jobs{state=\"running\"}"), 2);
    EXPECT_EQ(p.at("tessera_jobs{state=\"queued\"}"), 0);  // every state, also when zero
    EXPECT_EQ(p.at("tessera_jobs{state=\"paused\"}"), 0);
    EXPECT_EQ(p.at("tessera_units{state=\"done\"}"), 7);
    EXPECT_DOUBLE_EQ(p.at("tessera_merge_seconds_total"), 0.25);
    for (const char* name :
         {"tessera_units{state=\"pending\"}", "tessera_units{state=\"leased\"}",
          "tessera_leases_active", "tessera_lease_expiries_total",
          "tessera_duplicates_dropped_total", "tessera_invalid_samples_total",
          "tessera_workers_online", "tessera_merges_total", "tessera_tile_bytes_received_total"})
        EXPECT_TRUE(p.count(name)) << name;
}

TEST_F(DashboardTest, MetricsCountersMove) {
    start(100ms);
    submit(0, 2, 1);  // 4 units
    std::string w = worker("w");
    auto before = parsePrometheus(prometheusText(c_->metrics()));
    EXPECT_EQ(before.at("tessera_units{state=\"pending\"}"), 4);
    EXPECT_EQ(before.at("tessera_workers_online"), 1);
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    EXPECT_EQ(c_->metrics().leasesActive, 1u);
    ASSERT_TRUE(complete(w, l, 1.0f).merged());
    // A lease left to expire.
    ASSERT_TRUE(lease(w, &l));
    std::this_thread::sleep_for(150ms);
    c_->expireLeases();
    auto after = parsePrometheus(prometheusText(c_->metrics()));
    EXPECT_EQ(after.at("tessera_merges_total"), 1);
    EXPECT_GT(after.at("tessera_merge_seconds_total"), 0);
    EXPECT_GT(after.at("tessera_tile_bytes_received_total"), 0);
    EXPECT_EQ(after.at("tessera_lease_expiries_total"), 1);
    EXPECT_EQ(after.at("tessera_units{state=\"done\"}"), 1);
    EXPECT_EQ(after.at("tessera_units{state=\"pending\"}"), 3);
    EXPECT_EQ(after.at("tessera_leases_active"), 0);
    EXPECT_EQ(after.at("tessera_jobs{state=\"running\"}"), 1);
    // The expired lease's late result is a dropped duplicate.
    EXPECT_FALSE(complete(w, l, 1.0f).merged());
    EXPECT_EQ(c_->metrics().duplicatesDropped, 1u);
}

TEST_F(DashboardTest, RaisedPriorityIsServedFirst) {
    start();
    std::string a = submit(0), b = submit(0);
    std::string w = worker("w", /*threads=*/4);  // holds 9 leases at once: within its bound
    v1::JobInfo info;
    ASSERT_TRUE(c_->setPriority(b, 5, &info).ok());
    EXPECT_EQ(info.priority(), 5);
    v1::LeaseWorkReply l;
    for (int i = 0; i < 8; ++i) {  // all of b's units before any of a's
        ASSERT_TRUE(lease(w, &l));
        EXPECT_EQ(l.unit().job_id(), b) << "lease " << i;
    }
    ASSERT_TRUE(lease(w, &l));
    EXPECT_EQ(l.unit().job_id(), a);
    EXPECT_EQ(c_->setPriority("no-such-job", 1, &info).error_code(), grpc::StatusCode::NOT_FOUND);
    v1::JobState st;
    ASSERT_TRUE(c_->cancel(a, &st).ok());
    EXPECT_EQ(c_->setPriority(a, 1, &info).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(DashboardTest, TileStatsAndConvergenceFollowThePasses) {
    start();
    std::string job = submit(0, 3, 1);  // 2 tiles x 3 passes
    std::string w = worker("w");
    std::vector<Coordinator::TileStat> tiles;
    std::vector<Coordinator::ConvergencePoint> pts;
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));  // pass 0, tile 0
    ASSERT_TRUE(complete(w, l, 1.0f).merged());
    ASSERT_TRUE(c_->tileStats(job, &tiles).ok());
    ASSERT_EQ(tiles.size(), 2u);
    EXPECT_EQ(tiles[0].spp, 1u);
    EXPECT_EQ(tiles[0].passes, 1u);
    EXPECT_LT(tiles[0].relMse, 0);  // unknown before two passes
    EXPECT_EQ(tiles[1].spp, 0u);
    EXPECT_EQ(tiles[1].rect.x0, 32);
    // All but the last unit, a different value per pass so that the spread is not zero.
    for (float v : {1.0f, 2.0f, 2.0f, 3.0f}) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, v).merged());
    }
    ASSERT_TRUE(c_->tileStats(job, &tiles).ok());
    EXPECT_EQ(tiles[0].spp, 3u);
    EXPECT_EQ(tiles[1].spp, 2u);
    for (const auto& t : tiles) EXPECT_GT(t.relMse, 0);
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(complete(w, l, 3.0f).merged());
    ASSERT_TRUE(c_->tileStats(job, &tiles).ok());
    for (const auto& t : tiles) {
        EXPECT_EQ(t.spp, 3u);
        EXPECT_EQ(t.passes, 3u);
    }
    ASSERT_TRUE(c_->convergence(job, &pts).ok());
    // The log has a row per merged unit here (a quarter of 2 tiles); error estimates exist
    // once every pixel has two passes: after units 4, 5 and 6 (2, 2.5 and 3 spp).
    ASSERT_EQ(pts.size(), 3u);
    EXPECT_DOUBLE_EQ(pts[0].spp, 2.0);
    EXPECT_DOUBLE_EQ(pts[1].spp, 2.5);
    EXPECT_DOUBLE_EQ(pts[2].spp, 3.0);
    EXPECT_LE(pts[0].seconds, pts[2].seconds);
    EXPECT_GT(pts[2].errorEstimate, 0);
    // Each point says whether its estimate can be trusted: 3 passes are too few.
    for (const auto& p : pts) EXPECT_EQ(p.estimateReliable, 0);
    EXPECT_LT(pts[2].relMse, 0);  // no reference
    v1::JobInfo info;
    ASSERT_TRUE(c_->getJob(job, &info).ok());
    // The log keeps 10 significant digits (the job is done: its rows are read from the file).
    EXPECT_NEAR(info.error_estimate(), pts[2].errorEstimate, 1e-9 * info.error_estimate());
    EXPECT_EQ(c_->tileStats("nope", &tiles).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(DashboardTest, BlocklistsNameTheJob) {
    start();
    std::string job = submit(0, 4, 1);
    std::string bad = worker("bad"), good = worker("good");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(lease(bad, &l));
        fail(bad, l);
        ASSERT_TRUE(lease(good, &l));
        ASSERT_TRUE(complete(good, l, 1.0f).merged());
    }
    auto b = c_->blocklists();
    ASSERT_EQ(b.count(bad), 1u);
    EXPECT_EQ(b[bad], std::vector<std::string>{job});
    EXPECT_EQ(b.count(good), 0u);
}

TEST_F(DashboardTest, PreviewAppliesExposure) {
    start();
    std::string job = submit(0, 1, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(complete(w, l, 0.1f).merged());
    std::string dark, bright;
    uint64_t spp = 0;
    ASSERT_TRUE(c_->preview(job, 0.0f, &dark, &spp).ok());
    ASSERT_TRUE(c_->preview(job, 2.0f, &bright, &spp).ok());
    EXPECT_EQ(dark.substr(1, 3), "PNG");
    EXPECT_NE(dark, bright);
    // Done: the preview comes from the final image, exposure still applied.
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(complete(w, l, 0.1f).merged());
    std::string doneDark, doneBright;
    ASSERT_TRUE(c_->preview(job, 0.0f, &doneDark, &spp).ok());
    ASSERT_TRUE(c_->preview(job, 2.0f, &doneBright, &spp).ok());
    EXPECT_EQ(spp, 1u);
    EXPECT_NE(doneDark, doneBright);
}

TEST_F(DashboardTest, HttpRoutesGoThroughTheAccessCheck) {
    start();
    std::string job = submit(0, 1, 1);
    std::vector<std::pair<std::string, HttpAccess>> seen;
    std::mutex mu;
    HttpOptions opts;
    opts.listen = "127.0.0.1:0";
    opts.check = [&](const std::string& auth, HttpAccess access) {
        std::lock_guard<std::mutex> g(mu);
        seen.emplace_back(auth, access);
        if (auth.empty()) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "no token");
        if (auth != "Bearer good")
            return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, "bad token");
        return grpc::Status::OK;
    };
    HttpServer http(*c_, opts);
    ASSERT_GT(http.port(), 0);
    httplib::Client cli("127.0.0.1", http.port());
    const httplib::Headers good{{"Authorization", "Bearer good"}};

    auto r = cli.Get("/");  // the page itself is public
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_NE(r->body.find("<title>Tessera dashboard</title>"), std::string::npos);
    r = cli.Get("/app.js");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
    r = cli.Get("/metrics");
    ASSERT_TRUE(r);
    EXPECT_EQ(parsePrometheus(r->body).at("tessera_jobs{state=\"queued\"}"), 1);

    r = cli.Get("/api/jobs");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 401);
    EXPECT_EQ(r->get_header_value("WWW-Authenticate"), "Bearer");
    EXPECT_EQ(json::parse(r->body)["error"], "no token");
    r = cli.Get("/api/jobs", httplib::Headers{{"Authorization", "Bearer bad"}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403);
    r = cli.Get("/api/jobs", good);
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200);
    json jobs = json::parse(r->body)["jobs"];
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0]["id"], job);
    EXPECT_EQ(jobs[0]["state"], "queued");
    EXPECT_TRUE(jobs[0]["error_estimate"].is_null());
    EXPECT_EQ(jobs[0]["estimate_reliable"], false);  // and why not
    EXPECT_NE(jobs[0]["estimate_note"].get<std::string>().find("too few"), std::string::npos);
    EXPECT_TRUE(jobs[0]["eta_seconds"].is_null());

    r = cli.Get("/api/jobs/" + job + "/image.png?exposure=1.5", good);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
    r = cli.Get("/api/jobs/" + job + "/image.png?exposure=bright", good);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    r = cli.Get("/api/jobs/nope", good);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404);

    // Mutations: the check sees Write; a form post (no JSON) is refused before anything.
    auto checks = [&] {
        std::lock_guard<std::mutex> g(mu);
        return seen.size();
    };
    const size_t beforeForm = checks();
    r = cli.Post("/api/jobs/" + job + "/priority", good, "priority=3",
                 "application/x-www-form-urlencoded");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 415);
    EXPECT_EQ(checks(), beforeForm);
    r = cli.Post("/api/jobs/" + job + "/priority", good, R"({"priority": "high"})",
                 "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    r = cli.Post("/api/jobs/" + job + "/priority", R"({"priority": 3})", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 401);
    r = cli.Post("/api/jobs/" + job + "/priority", good, R"({"priority": 3})", "application/json");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(json::parse(r->body)["priority"], 3);
    r = cli.Post("/api/jobs/" + job + "/cancel", good, "{}", "application/json");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200);
    EXPECT_EQ(json::parse(r->body)["state"], "cancelled");
    r = cli.Post("/api/jobs/" + job + "/priority", good, R"({"priority": 4})", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409);

    std::lock_guard<std::mutex> g(mu);
    bool sawWrite = false;
    for (auto& [auth, access] : seen) sawWrite |= access == HttpAccess::Write;
    EXPECT_TRUE(sawWrite);
}

TEST_F(DashboardTest, HttpListenErrorsAreClear) {
    start();
    HttpOptions opts;
    opts.listen = "127.0.0.1";
    EXPECT_THROW(std::make_unique<HttpServer>(*c_, opts), Error);
    opts.listen = "127.0.0.1:99999";
    EXPECT_THROW(std::make_unique<HttpServer>(*c_, opts), Error);
    opts.listen = "127.0.0.1:0";
    HttpServer first(*c_, opts);
    opts.listen = "127.0.0.1:" + std::to_string(first.port());
    try {
        HttpServer second(*c_, opts);
        ADD_FAILURE() << "a second server bound the same port";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("cannot listen"), std::string::npos) << e.what();
    }
    first.stop();
    first.stop();  // idempotent
}

}  // namespace
