// The units' logs on the coordinator (unit_logs.h), through raw gRPC as a worker and a client
// send them: a result's log is read back with GetUnitLog, an oversized one is cut, invalid
// UTF-8 is repaired, failures keep theirs, the logs survive a restart and go with the job
// (delete, retention); the store's own bounds per unit and per job.
#include <gtest/gtest.h>

#include <fstream>

#include "hostile_fixture.h"
#include "tessera/farm/utf8.h"
#include "unit_logs.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;

namespace {

namespace fs = std::filesystem;

class UnitLogTest : public HostileTest {
protected:
    grpc::Status unitLog(const std::string& job, uint32_t unit, v1::GetUnitLogReply* rep) {
        v1::GetUnitLogRequest r;
        r.set_job_id(job);
        r.set_unit(unit);
        *rep = v1::GetUnitLogReply();
        auto c = ctx();
        return client_->GetUnitLog(c.get(), r, rep);
    }
    v1::GetUnitLogReply unitLogOk(const std::string& job, uint32_t unit) {
        v1::GetUnitLogReply rep;
        grpc::Status s = unitLog(job, unit, &rep);
        EXPECT_TRUE(s.ok()) << s.error_message();
        return rep;
    }
    // Leases a unit and returns its tile with `log`.
    uint32_t completeWithLog(const std::string& w, const std::string& log) {
        v1::LeaseWorkReply l;
        EXPECT_TRUE(lease(w, &l));
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
        r.set_unit_log(log);
        v1::CompleteWorkReply rep;
        grpc::Status st = completeRaw(r, &rep);
        EXPECT_TRUE(st.ok()) << st.error_message();
        EXPECT_TRUE(rep.merged()) << rep.note();
        return l.unit().unit();
    }
    fs::path logFile(const std::string& job) const {
        return UnitLogs::pathOf(dir_ / "results", job);
    }
};

TEST_F(UnitLogTest, AResultsLogIsReadBackWithItsAttempt) {
    start();
    const std::string job = submitOk(spec(2));
    const std::string w = registerWorker("w1");
    const uint32_t u = completeWithLog(w,
                                       "   0.001 scene loaded in 0.2 s\n   0.100 warn  3 "
                                       "invalid samples dropped\n");
    v1::GetUnitLogReply rep = unitLogOk(job, u);
    ASSERT_EQ(rep.attempts_size(), 1);
    EXPECT_EQ(rep.attempts(0).worker(), "w1");
    EXPECT_EQ(rep.attempts(0).attempt(), 1u);
    EXPECT_FALSE(rep.attempts(0).failed());
    EXPECT_FALSE(rep.attempts(0).cut());
    EXPECT_GT(rep.attempts(0).time_unix(), 0);
    EXPECT_NE(rep.attempts(0).text().find("3 invalid samples dropped"), std::string::npos);
    // Another unit has none yet; one beyond the job's units is out of range; an unknown job
    // is not found.
    EXPECT_EQ(unitLogOk(job, u == 0 ? 1 : 0).attempts_size(), 0);
    EXPECT_EQ(unitLog(job, 1000, &rep).error_code(), grpc::StatusCode::OUT_OF_RANGE);
    EXPECT_EQ(unitLog("job-nope", 0, &rep).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(UnitLogTest, AFailureKeepsItsLogBesideTheNextAttempts) {
    start();
    const std::string job = submitOk(spec(1));
    const std::string w = registerWorker("w1");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    const uint32_t u = l.unit().unit();
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(l.lease_id());
    r.set_error("cannot load the scene");
    r.set_unit_log("   0.002 error the unit failed: cannot load the scene\n");
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(r, &rep).ok());
    // The unit comes back; its second attempt is merged.
    const std::string w2 = registerWorker("w2");
    for (;;) {
        ASSERT_TRUE(lease(w2, &l));
        v1::CompleteWorkRequest ok;
        ok.set_worker_id(w2);
        ok.set_lease_id(l.lease_id());
        ok.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
        ok.set_unit_log("done\n");
        ASSERT_TRUE(completeRaw(ok, &rep).ok());
        if (l.unit().unit() == u) break;
    }
    v1::GetUnitLogReply got = unitLogOk(job, u);
    ASSERT_EQ(got.attempts_size(), 2);
    EXPECT_TRUE(got.attempts(0).failed());
    EXPECT_EQ(got.attempts(0).attempt(), 1u);
    EXPECT_EQ(got.attempts(0).worker(), "w1");
    EXPECT_NE(got.attempts(0).text().find("cannot load the scene"), std::string::npos);
    EXPECT_FALSE(got.attempts(1).failed());
    EXPECT_EQ(got.attempts(1).attempt(), 2u);
    EXPECT_EQ(got.attempts(1).worker(), "w2");
}

TEST_F(UnitLogTest, AnOversizedLogIsCutAndInvalidUtf8Repaired) {
    start();
    const std::string job = submitOk(spec(2));
    const std::string w = registerWorker("w1");
    std::string huge = "\xff\xfe not UTF-8\n";
    while (huge.size() < 1000000) huge += "\xc3\xa9 a long line of a worker that says a lot\n";
    const uint32_t u = completeWithLog(w, huge);
    v1::GetUnitLogReply rep = unitLogOk(job, u);
    ASSERT_EQ(rep.attempts_size(), 1);
    const std::string& t = rep.attempts(0).text();
    EXPECT_TRUE(rep.attempts(0).cut());
    EXPECT_LE(t.size(), kMaxUnitLogBytes);
    EXPECT_GT(t.size(), kMaxUnitLogBytes / 2);
    EXPECT_TRUE(farm::isValidUtf8(t));
    EXPECT_EQ(t.rfind("\xef\xbf\xbd", 0), 0u) << t.substr(0, 16);  // U+FFFD for the bad bytes
    EXPECT_LT(fs::file_size(logFile(job)), 2 * kMaxUnitLogBytes);
}

TEST_F(UnitLogTest, TheLogsSurviveARestart) {
    start();
    const std::string job = submitOk(spec(2));
    const std::string w = registerWorker("w1");
    const uint32_t u = completeWithLog(w, "kept across a restart\n");
    stop();
    start();
    v1::GetUnitLogReply rep = unitLogOk(job, u);
    ASSERT_EQ(rep.attempts_size(), 1);
    EXPECT_EQ(rep.attempts(0).text(), "kept across a restart\n");
    EXPECT_EQ(rep.attempts(0).worker(), "w1");
}

TEST_F(UnitLogTest, TheLogsGoWithTheDeletedJob) {
    start();
    const std::string job = submitOk(spec(2));
    const std::string w = registerWorker("w1");
    completeWithLog(w, "to be deleted\n");
    ASSERT_TRUE(fs::exists(logFile(job)));
    v1::DeleteJobRequest d;
    d.set_job_id(job);
    v1::DeleteJobReply drep;
    auto c = ctx();
    ASSERT_TRUE(client_->DeleteJob(c.get(), d, &drep).ok());
    EXPECT_FALSE(fs::exists(logFile(job)));
    v1::GetUnitLogReply rep;
    EXPECT_EQ(unitLog(job, 0, &rep).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(UnitLogTest, TheLogsGoWithAJobRetired) {
    opts_.retention = RetentionPolicy{1, 0, 0};
    start();
    const std::string w = registerWorker("w1");
    const std::string first = submitOk(spec(1));
    while (job(first).state() != v1::JOB_STATE_DONE) completeWithLog(w, "first job\n");
    ASSERT_TRUE(fs::exists(logFile(first)));
    const std::string second = submitOk(spec(1));
    while (job(second).state() != v1::JOB_STATE_DONE) completeWithLog(w, "second job\n");
    coord_->applyRetention();
    EXPECT_FALSE(fs::exists(logFile(first)));
    EXPECT_TRUE(fs::exists(logFile(second)));
    // A restart keeps the kept job's logs (the sweep removes only what no job owns).
    stop();
    start();
    EXPECT_TRUE(fs::exists(logFile(second)));
    EXPECT_EQ(unitLogOk(second, 0).attempts(0).text(), "second job\n");
}

TEST(UnitLogs, KeepTheLatestAttemptsOfAUnit) {
    const fs::path dir = "unit-logs-attempts";
    fs::remove_all(dir);
    fs::create_directories(dir);
    UnitLogs logs(dir);
    for (uint32_t a = 1; a <= kMaxUnitLogAttempts + 3; ++a)
        logs.record("job-a", {{7, a, true, false, 1.0, "w", fmt::format("attempt {}\n", a)}});
    const std::vector<UnitLogEntry> got = logs.read("job-a", 7);
    ASSERT_EQ(got.size(), kMaxUnitLogAttempts);
    EXPECT_EQ(got.front().attempt, 4u);
    EXPECT_EQ(got.back().text, fmt::format("attempt {}\n", kMaxUnitLogAttempts + 3));
}

TEST(UnitLogs, AJobsLogsStayWithinTheirBoundTheOldestGoingFirst) {
    const fs::path dir = "unit-logs-bound";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const uint64_t bound = 64 * 1024;
    UnitLogs logs(dir, bound);
    const std::string text(1000, 'x');
    for (uint32_t u = 0; u < 500; ++u) logs.record("job-b", {{u, 1, false, false, 1.0, "w", text}});
    EXPECT_LE(fs::file_size(UnitLogs::pathOf(dir, "job-b")), bound);
    EXPECT_TRUE(logs.read("job-b", 0).empty());
    EXPECT_EQ(logs.read("job-b", 499).size(), 1u);
    EXPECT_EQ(logs.read("job-b", 499).front().text, text);
}

TEST(UnitLogs, ATornLastEntryIsIgnored) {
    const fs::path dir = "unit-logs-torn";
    fs::remove_all(dir);
    fs::create_directories(dir);
    UnitLogs logs(dir);
    logs.record("job-c", {{1, 1, false, false, 1.0, "w", "whole\n"}});
    logs.record("job-c", {{1, 2, false, false, 1.0, "w", "torn at the end\n"}});
    const fs::path f = UnitLogs::pathOf(dir, "job-c");
    fs::resize_file(f, fs::file_size(f) - 5);
    const std::vector<UnitLogEntry> got = logs.read("job-c", 1);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0].text, "whole\n");
}

}  // namespace
