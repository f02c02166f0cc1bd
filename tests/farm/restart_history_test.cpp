// A restart forgets nothing: every ended job (done, failed, cancelled, target-error) shows
// after a restart what it showed before — passes, spp, units and their states, attempts and
// their errors, who rendered what, rates — whether the coordinator was killed (kill -9) or
// stopped (SIGTERM: flush, then stop).
#include <sqlite3.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "hostile_fixture.h"
#include "job_history.h"
#include "tessera/farm/utf8.h"

namespace tessera::coord::testing {
namespace {

using namespace std::chrono_literals;

enum class Stop { Kill, Term };

class RestartHistory : public HostileTest {
protected:
    void restart(Stop how) {
        if (how == Stop::Term && coord_) coord_->flush();
        start();
    }

    v1::ListUnitsReply units(const std::string& id, bool failedOnly = false) {
        v1::ListUnitsRequest r;
        r.set_job_id(id);
        r.set_failed_only(failedOnly);
        v1::ListUnitsReply rep;
        auto c = ctx();
        EXPECT_TRUE(client_->ListUnits(c.get(), r, &rep).ok());
        return rep;
    }
    // The dashboard's heat map.
    std::vector<TileStat> tiles(const std::string& id) {
        std::vector<TileStat> out;
        EXPECT_TRUE(coord_->tileStats(id, &out).ok());
        return out;
    }
    v1::JobInfo waitEnded(const std::string& id) {
        for (int i = 0; i < 500; ++i) {
            v1::JobInfo j = job(id);
            if (farm::isTerminal(j.state())) return j;
            std::this_thread::sleep_for(10ms);
        }
        ADD_FAILURE() << "job " << id << " did not end";
        return job(id);
    }
    void cancel(const std::string& id) {
        v1::CancelJobRequest r;
        r.set_job_id(id);
        v1::CancelJobReply rep;
        auto c = ctx();
        ASSERT_TRUE(client_->CancelJob(c.get(), r, &rep).ok());
    }

    // What a client sees of the job, less what a restart legitimately changes (worker ids,
    // which are new after a restart, and the storage line of a running job).
    static void expectSameJob(const v1::JobInfo& a, const v1::JobInfo& b) {
        EXPECT_EQ(a.state(), b.state());
        EXPECT_EQ(a.units_total(), b.units_total());
        EXPECT_EQ(a.units_done(), b.units_done());
        EXPECT_EQ(a.passes(), b.passes());
        EXPECT_EQ(a.passes_done(), b.passes_done());
        EXPECT_EQ(a.spp_reached(), b.spp_reached());
        EXPECT_EQ(a.spp_max_reached(), b.spp_max_reached());
        EXPECT_EQ(a.failed_attempts(), b.failed_attempts());
        EXPECT_EQ(a.samples_total(), b.samples_total());
        EXPECT_EQ(a.invalid_samples(), b.invalid_samples());
        EXPECT_EQ(a.error(), b.error());
        EXPECT_DOUBLE_EQ(a.error_estimate(), b.error_estimate());
        // The rate (units over render time) follows from these two.
        EXPECT_NEAR(a.render_seconds(), b.render_seconds(), 1e-6);
    }
    static void expectSameUnits(const v1::ListUnitsReply& a, const v1::ListUnitsReply& b) {
        ASSERT_EQ(a.total(), b.total());
        ASSERT_EQ(a.units_size(), b.units_size());
        for (int i = 0; i < a.units_size(); ++i) {
            const v1::UnitInfo &x = a.units(i), &y = b.units(i);
            SCOPED_TRACE("unit " + std::to_string(x.unit()));
            EXPECT_EQ(x.unit(), y.unit());
            EXPECT_EQ(v1::UnitState_Name(x.state()), v1::UnitState_Name(y.state()));
            EXPECT_EQ(x.attempts(), y.attempts());
            EXPECT_EQ(x.worker(), y.worker());
            EXPECT_FLOAT_EQ(float(x.render_seconds()), float(y.render_seconds()));
            ASSERT_EQ(x.failures_size(), y.failures_size());
            for (int f = 0; f < x.failures_size(); ++f) {
                EXPECT_EQ(x.failures(f).error(), y.failures(f).error());
                EXPECT_EQ(x.failures(f).worker(), y.failures(f).worker());
                EXPECT_DOUBLE_EQ(x.failures(f).time_unix(), y.failures(f).time_unix());
            }
        }
    }
    static void expectSameTiles(const std::vector<TileStat>& a, const std::vector<TileStat>& b) {
        ASSERT_EQ(a.size(), b.size());
        for (size_t i = 0; i < a.size(); ++i) {
            EXPECT_EQ(a[i].spp, b[i].spp) << "tile " << i;
            EXPECT_EQ(a[i].passes, b[i].passes) << "tile " << i;
            EXPECT_DOUBLE_EQ(a[i].relMse, b[i].relMse) << "tile " << i;
        }
    }
    void expectSameAfterRestart(const std::string& id, Stop how) {
        const v1::JobInfo before = job(id);
        const v1::ListUnitsReply unitsBefore = units(id), failedBefore = units(id, true);
        const std::vector<TileStat> tilesBefore = tiles(id);
        restart(how);
        expectSameJob(before, job(id));
        expectSameUnits(unitsBefore, units(id));
        expectSameUnits(failedBefore, units(id, true));
        expectSameTiles(tilesBefore, tiles(id));
        // And a second restart, from what the first one recovered.
        restart(Stop::Kill);
        expectSameJob(before, job(id));
        expectSameUnits(unitsBefore, units(id));
    }

    // Renders `n` units of whatever is pending, the value of each varying with its pass
    // (so that tiles have an error estimate that is not zero).
    void renderSome(const std::string& w, int n, float seconds = 0.25f) {
        v1::LeaseWorkReply l;
        for (int i = 0; i < n && lease(w, &l); ++i) {
            v1::CompleteWorkRequest r;
            r.set_worker_id(w);
            r.set_lease_id(l.lease_id());
            const float v = 0.2f + 0.6f * float((l.unit().pass() * 7 + l.unit().tile_index()) % 5);
            r.set_tile_exr(encodeTileExr(tileFor(l.unit(), v, 1)));
            r.set_render_seconds(seconds + 0.01 * i);
            v1::CompleteWorkReply rep;
            ASSERT_TRUE(completeRaw(r, &rep).ok());
        }
    }
};

class RestartHistoryBoth : public RestartHistory, public ::testing::WithParamInterface<Stop> {};

TEST_P(RestartHistoryBoth, ADoneJobKeepsItsPassesUnitsAndWorkers) {
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w-done");
    renderSome(w, 100);
    const v1::JobInfo done = waitEnded(id);
    ASSERT_EQ(done.state(), v1::JOB_STATE_DONE);
    ASSERT_EQ(done.passes_done(), 4u);
    ASSERT_EQ(done.spp_reached(), 4u);
    expectSameAfterRestart(id, GetParam());
    // Every unit names who rendered it.
    const v1::ListUnitsReply all = units(id);
    for (const auto& u : all.units()) EXPECT_EQ(u.worker(), "w-done");
}

TEST_P(RestartHistoryBoth, ACancelledJobKeepsWhatItHadMerged) {
    start();
    const std::string id = submitOk(spec(8));
    const std::string w = registerWorker("w-cancel");
    renderSome(w, 5);
    cancel(id);
    const v1::JobInfo c = waitEnded(id);
    ASSERT_EQ(c.state(), v1::JOB_STATE_CANCELLED);
    ASSERT_EQ(c.units_done(), 5u);
    ASSERT_EQ(c.passes_done(), 2u);
    expectSameAfterRestart(id, GetParam());
    EXPECT_EQ(job(id).units_done(), 5u);
}

TEST_P(RestartHistoryBoth, AFailedJobKeepsItsAttemptsAndTheirErrors) {
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w-fail");
    renderSome(w, 2);
    v1::LeaseWorkReply l;
    for (int i = 0; i < opts_.maxAttempts; ++i) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(failLease(w, l, "out of luck, attempt " + std::to_string(i + 1)).ok());
    }
    const v1::JobInfo f = waitEnded(id);
    ASSERT_EQ(f.state(), v1::JOB_STATE_FAILED);
    // The reason names the worker as users know it (`units`, the dashboard), not by its id.
    EXPECT_NE(f.error().find("from worker w-fail:"), std::string::npos) << f.error();
    ASSERT_GT(units(id, true).units_size(), 0);
    // The unit whose attempts ran out is listed as failed, not pending.
    const v1::ListUnitsReply tried = units(id, true);
    int failedUnits = 0;
    for (const auto& u : tried.units())
        if (u.attempts() >= uint32_t(opts_.maxAttempts)) {
            EXPECT_EQ(v1::UnitState_Name(u.state()), "UNIT_STATE_FAILED") << "unit " << u.unit();
            ++failedUnits;
        }
    EXPECT_EQ(failedUnits, 1);
    expectSameAfterRestart(id, GetParam());
    const v1::ListUnitsReply failed = units(id, true);
    ASSERT_GT(failed.units_size(), 0);
    int errors = 0;
    for (const auto& u : failed.units()) errors += u.failures_size();
    EXPECT_EQ(errors, opts_.maxAttempts);
}

TEST_P(RestartHistoryBoth, ATargetErrorJobKeepsItsPlanPerTile) {
    start();
    v1::JobSpec s = spec(16);
    s.set_target_error(1e-9);  // never reached: every tile goes on to its cap
    s.set_min_passes(2);
    const std::string id = submitOk(s);
    const std::string w = registerWorker("w-target");
    renderSome(w, 7);
    // Some units are scheduled (pending), others not yet: both states must come back.
    cancel(id);
    const v1::JobInfo c = waitEnded(id);
    ASSERT_EQ(c.state(), v1::JOB_STATE_CANCELLED);
    bool unscheduled = false;
    const v1::ListUnitsReply all = units(id);
    for (const auto& u : all.units()) unscheduled |= u.state() == v1::UNIT_STATE_UNSCHEDULED;
    ASSERT_TRUE(unscheduled);
    expectSameAfterRestart(id, GetParam());
}

TEST_P(RestartHistoryBoth, ADoneTargetErrorJobKeepsItsSppPerTile) {
    start();
    v1::JobSpec s = spec(16);
    s.set_target_error(0.05);
    const std::string id = submitOk(s);
    const std::string w = registerWorker("w-target-done");
    renderSome(w, 1000);
    const v1::JobInfo d = waitEnded(id);
    ASSERT_EQ(d.state(), v1::JOB_STATE_DONE);
    ASSERT_GT(d.spp_max_reached(), 0u);
    expectSameAfterRestart(id, GetParam());
}

INSTANTIATE_TEST_SUITE_P(Stop, RestartHistoryBoth, ::testing::Values(Stop::Kill, Stop::Term),
                         [](const auto& info) {
                             return info.param == Stop::Kill ? "Kill" : "Term";
                         });

// A running job's failed attempts and their errors come back after a restart too.
TEST_F(RestartHistory, ARunningJobKeepsItsFailuresErrors) {
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w-run");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(failLease(w, l, "first failure").ok());
    const v1::ListUnitsReply before = units(id, true);
    ASSERT_EQ(before.units_size(), 1);
    restart(Stop::Kill);
    expectSameUnits(before, units(id, true));
}

}  // namespace
}  // namespace tessera::coord::testing

namespace tessera::coord::testing {
namespace {

// A history that does not match its job is not applied: the job is listed without it.
TEST(JobHistory, RoundTripsAndRefusesDamage) {
    UnitLayout l;
    l.width = 64;
    l.height = 32;
    l.tileSize = 32;
    l.spp = 4;
    l.passSpp = 1;
    Job j;
    j.units = UnitBook(l, 1000);
    j.units.scheduleInitial();
    for (int i = 0; i < 3; ++i) {
        const uint32_t u = j.units.take();
        ASSERT_TRUE(j.units.beginMerge(u));
        j.units.finishMerge(u);
        j.noteRendered(u, "w" + std::to_string(i % 2), 0.5 + i);
    }
    const std::string bytes = encodeJobHistory(j);
    Job k;
    k.units = UnitBook(l, 1000);
    ASSERT_EQ(applyJobHistory(bytes, /*ended=*/true, &k), "");
    EXPECT_EQ(k.units.done(), 3u);
    EXPECT_EQ(k.units.passesDone(), 1u);
    EXPECT_EQ(k.unitWorkers, j.unitWorkers);
    for (uint32_t u = 0; u < k.units.size(); ++u) {
        EXPECT_EQ(k.units[u].by, j.units[u].by);
        EXPECT_EQ(k.units[u].seconds, j.units[u].seconds);
    }
    std::string flipped = bytes;
    flipped[flipped.size() / 2] ^= 0x10;
    Job m;
    m.units = UnitBook(l, 1000);
    EXPECT_NE(applyJobHistory(flipped, true, &m), "");
    EXPECT_NE(applyJobHistory(bytes.substr(0, bytes.size() - 3), true, &m), "");
    EXPECT_EQ(m.units.done(), 0u);
    l.spp = 8;  // another layout
    m.units = UnitBook(l, 1000);
    EXPECT_NE(applyJobHistory(bytes, true, &m), "");
}

// A state database of the first schema opens, gains the new columns and keeps its jobs.
TEST(SqliteStore, ADatabaseOfSchemaOneIsMigrated) {
    const std::filesystem::path dir = "restart-history-migrate";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::filesystem::path file = dir / "tessera.db";
    {
        sqlite3* db = nullptr;
        ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
        v1::JobSpec spec;
        spec.set_width(8);
        spec.set_priority(5);
        const std::string specBytes = spec.SerializeAsString();
        const char* sql[] = {
            "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)",
            "INSERT INTO meta VALUES ('schema_version', '1')",
            R"(CREATE TABLE jobs (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, spec BLOB NOT NULL,
               state INTEGER NOT NULL, error TEXT, submitted REAL, started REAL, finished REAL,
               render_seconds REAL, result_exr TEXT, result_png TEXT, duplicates INTEGER,
               failed_attempts INTEGER, worker_failures TEXT, invalid_samples INTEGER,
               samples_total INTEGER, error_estimate REAL, client TEXT))",
            R"(CREATE TABLE unit_attempts (job TEXT NOT NULL REFERENCES jobs(id),
               unit INTEGER NOT NULL, attempts INTEGER NOT NULL, PRIMARY KEY (job, unit)))",
            "INSERT INTO unit_attempts VALUES ('job-1', 3, 2)"};
        for (const char* s : sql)
            ASSERT_EQ(sqlite3_exec(db, s, nullptr, nullptr, nullptr), SQLITE_OK) << s;
        sqlite3_stmt* st = nullptr;
        ASSERT_EQ(
            sqlite3_prepare_v2(db,
                               "INSERT INTO jobs VALUES ('job-1', 1, ?1, 5, 'cut \xC3', 0, 0, "
                               "0, 2.5, '', '', 0, 0, '{}', 0, 0, -1, 'local')",
                               -1, &st, nullptr),
            SQLITE_OK);
        sqlite3_bind_blob(st, 1, specBytes.data(), int(specBytes.size()), SQLITE_TRANSIENT);
        ASSERT_EQ(sqlite3_step(st), SQLITE_DONE);
        sqlite3_finalize(st);
        sqlite3_close(db);
    }
    SqliteStateStore s(file);
    auto jobs = s.loadJobs();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].spec.width(), 8);
    EXPECT_EQ(jobs[0].spec.priority(), 5);  // no priority column yet: the spec's
    EXPECT_TRUE(farm::isValidUtf8(jobs[0].error));
    EXPECT_TRUE(jobs[0].history.empty());
    // Not kept then: not known.
    EXPECT_EQ(jobs[0].estimateReliability, v1::ESTIMATE_RELIABILITY_UNSPECIFIED);
    EXPECT_EQ(s.loadUnitAttempts("job-1").at(3), 2);
    s.saveUnitFailures("job-1", 3, "x");
    s.saveJobHistory("job-1", "h");
    jobs[0].spec.set_priority(7);
    jobs[0].estimateReliability = v1::ESTIMATE_RELIABILITY_HALVES_DISAGREE;
    s.saveJob(jobs[0]);
    jobs = s.loadJobs();
    EXPECT_EQ(jobs[0].estimateReliability, v1::ESTIMATE_RELIABILITY_HALVES_DISAGREE);
    EXPECT_EQ(jobs[0].history, "h");
    EXPECT_EQ(jobs[0].spec.priority(), 7);
    EXPECT_EQ(s.loadUnitFailures("job-1").at(3), "x");
    // The spec is written with the new job only; later saves leave it alone (but for its
    // priority, which has a column of its own).
    jobs[0].spec.set_width(999);
    s.saveJob(jobs[0]);
    EXPECT_EQ(s.loadJobs()[0].spec.width(), 8);
    // Attempts back to 0 (a retried job) forget the failures.
    s.saveUnitAttempts("job-1", 3, 0);
    EXPECT_TRUE(s.loadUnitFailures("job-1").empty());
}

}  // namespace
}  // namespace tessera::coord::testing
