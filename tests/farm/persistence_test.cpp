// The coordinator's durable state, in-process: the journal and its torn tails, the
// estimator's checkpoint bytes, the SQLite records, and a coordinator destroyed mid-job (as by
// kill -9: no flush) that resumes on the same state with every acknowledged merge kept, none
// merged twice, and the units that were leased handed out again.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <fstream>
#include <set>
#include <thread>

#include "coordinator_fixture.h"
#include "journal.h"
#include "tessera/error.h"
#include "tessera/job/job_image.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::CoordinatorTest;
using namespace std::chrono_literals;

namespace {

namespace fs = std::filesystem;

std::vector<std::pair<uint32_t, std::string>> replayAll(const fs::path& dir, size_t* torn) {
    std::vector<std::pair<uint32_t, std::string>> v;
    *torn =
        Journal::replay(dir, [&](uint32_t u, std::string b) { v.emplace_back(u, b); }).problems();
    return v;
}

TEST(Journal, ReplaysWhatWasAppendedAndSkipsATornTail) {
    fs::path dir = "journal-test";
    fs::remove_all(dir);
    {
        Journal j(dir);
        j.append(3, "three");
        j.append(7, std::string(100000, 'x'));
        j.sync();
    }
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    ASSERT_EQ(v.size(), 2u);
    EXPECT_EQ(v[0].first, 3u);
    EXPECT_EQ(v[0].second, "three");
    EXPECT_EQ(v[1].second.size(), 100000u);
    EXPECT_EQ(torn, 0u);
    // A crash in the middle of the next append leaves half a record.
    fs::path file = dir / "journal-00000001.bin";
    auto size = fs::file_size(file);
    {
        Journal j(dir);  // a new generation; the old file stays
        j.append(9, "nine");
    }
    fs::resize_file(dir / "journal-00000002.bin", fs::file_size(dir / "journal-00000002.bin") - 2);
    v = replayAll(dir, &torn);
    EXPECT_EQ(v.size(), 2u);
    EXPECT_EQ(torn, 1u);
    // A flipped payload byte is caught by its checksum.
    {
        std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(size) - 10);
        f.put('y');
    }
    v = replayAll(dir, &torn);
    EXPECT_EQ(v.size(), 1u);
    EXPECT_EQ(torn, 2u);
}

TEST(Journal, RotationCarriesInFlightRecordsAndRetiresTheOldFiles) {
    fs::path dir = "journal-rotate";
    fs::remove_all(dir);
    Journal j(dir);
    j.append(1, "one");
    j.append(2, "two");
    std::string inflight = "two";
    auto obsolete = j.rotate({{2u, &inflight}});
    EXPECT_EQ(obsolete.size(), 1u);
    j.append(5, "five");
    Journal::writeCheckpoint(dir, "snapshot");
    j.retire(obsolete);
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    ASSERT_EQ(v.size(), 2u);
    EXPECT_EQ(v[0], std::make_pair(2u, std::string("two")));
    EXPECT_EQ(v[1], std::make_pair(5u, std::string("five")));
    EXPECT_EQ(Journal::readCheckpoint(dir), "snapshot");
}

TEST(Journal, ConcurrentSyncsShareOneFdatasync) {
    // Group commit: callers whose records were all appended before the first sync starts are
    // covered by that one sync; the others find their ticket synced and return.
    fs::path dir = "journal-group";
    fs::remove_all(dir);
    Journal j(dir);
    constexpr int kThreads = 8;
    std::vector<uint64_t> tickets(kThreads);
    for (int i = 0; i < kThreads; ++i)
        tickets[i] = j.append(uint32_t(i), std::string(1000 + i, char('a' + i)));
    for (int i = 1; i < kThreads; ++i) EXPECT_EQ(tickets[i], tickets[i - 1] + 1);
    std::vector<std::thread> ths;
    for (int i = 0; i < kThreads; ++i) ths.emplace_back([&, i] { j.sync(tickets[i]); });
    for (auto& t : ths) t.join();
    EXPECT_EQ(j.syncs(), 1u);
    j.sync(tickets[3]);  // already durable: no second fdatasync
    EXPECT_EQ(j.syncs(), 1u);
    uint64_t next = j.append(42, "late");
    j.sync(next);
    EXPECT_EQ(j.syncs(), 2u);
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    ASSERT_EQ(v.size(), size_t(kThreads) + 1);
    for (int i = 0; i < kThreads; ++i) {
        EXPECT_EQ(v[i].first, uint32_t(i));
        EXPECT_EQ(v[i].second, std::string(1000 + i, char('a' + i)));
    }
    EXPECT_EQ(torn, 0u);
}

TEST(Journal, ConcurrentAppendsAndSyncsKeepEveryRecordWhole) {
    // Many threads appending and syncing at once: every sync returns (no lost wake-up) and
    // every record replays whole (writes of one record never interleave with another's).
    fs::path dir = "journal-concurrent";
    fs::remove_all(dir);
    Journal j(dir);
    constexpr int kThreads = 8, kEach = 40;
    std::atomic<int> calls{0};
    std::vector<std::thread> ths;
    for (int i = 0; i < kThreads; ++i)
        ths.emplace_back([&, i] {
            for (int k = 0; k < kEach; ++k) {
                uint32_t u = uint32_t(i * kEach + k);
                std::string payload(500 + u, char('A' + u % 26));
                j.sync(j.append(u, payload, Journal::checksum(payload)));
                ++calls;
            }
        });
    for (auto& t : ths) t.join();
    EXPECT_EQ(calls.load(), kThreads * kEach);
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    EXPECT_EQ(torn, 0u);
    ASSERT_EQ(v.size(), size_t(kThreads * kEach));
    std::set<uint32_t> seen;
    for (auto& [u, b] : v) {
        EXPECT_EQ(b, std::string(500 + u, char('A' + u % 26)));
        seen.insert(u);
    }
    EXPECT_EQ(seen.size(), size_t(kThreads * kEach));
}

TEST(Journal, AppendOnlyQueuesAndSyncWritesTheRecords) {
    // The coordinator appends under its lock: no I/O there, the sync that follows writes.
    fs::path dir = "journal-queue";
    fs::remove_all(dir);
    Journal j(dir);
    const fs::path file = dir / "journal-00000001.bin";
    ASSERT_TRUE(fs::exists(file));  // created with the journal: a bad folder fails at once
    const uint64_t t = j.append(4, std::string(3000, 'q'));
    EXPECT_EQ(fs::file_size(file), 0u);
    EXPECT_EQ(j.syncs(), 0u);
    j.sync(t);
    EXPECT_GT(fs::file_size(file), 3000u);
    EXPECT_EQ(j.syncs(), 1u);
    // A rotation creates its file at the next sync, with the carried records.
    std::string carried = "carried";
    auto obsolete = j.rotate({{6u, &carried}});
    EXPECT_EQ(obsolete, std::vector<fs::path>{file});
    EXPECT_FALSE(fs::exists(dir / "journal-00000002.bin"));
    j.retire(obsolete);
    EXPECT_FALSE(fs::exists(file));
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    ASSERT_EQ(v.size(), 1u);
    EXPECT_EQ(v[0], std::make_pair(6u, carried));
    EXPECT_EQ(torn, 0u);
}

TEST(Journal, AFileThatCannotBeCreatedFailsItsRecordsAndTheNextGenerationWorks) {
    fs::path dir = "journal-nofolder";
    fs::remove_all(dir);
    Journal j(dir);
    std::string carried = "c";
    auto obsolete = j.rotate({{1u, &carried}});
    fs::remove_all(dir);  // the new generation's file cannot be created
    const uint64_t a = j.append(2, "two");
    EXPECT_THROW(j.sync(a), Error);
    fs::create_directories(dir);
    const uint64_t b = j.append(3, "three");
    EXPECT_NO_THROW(j.sync(b));
    EXPECT_THROW(j.sync(a), Error);  // still failed: it was never written
    size_t torn = 0;
    auto v = replayAll(dir, &torn);
    ASSERT_EQ(v.size(), 1u);
    EXPECT_EQ(v[0], std::make_pair(3u, std::string("three")));
}

namespace failing {
std::atomic<bool> fail{false};
int sync(int fd) {
    if (fail) {
        errno = EIO;
        return -1;
    }
    return ::fdatasync(fd);
}
}  // namespace failing

TEST(Journal, AFailedSyncFailsEveryRecordItCoveredEvenAfterALaterSuccess) {
    // After a failed fdatasync Linux may drop the dirty pages and report the next sync clean,
    // so a record covered by a failed sync must never be reported durable.
    fs::path dir = "journal-failing";
    fs::remove_all(dir);
    Journal j(dir);
    j.setSyncFunctionForTesting(failing::sync);
    uint64_t ok = j.append(1, "one");
    j.sync(ok);
    uint64_t a = j.append(2, "two"), b = j.append(3, "three");
    failing::fail = true;
    EXPECT_THROW(j.sync(a), Error);
    failing::fail = false;
    uint64_t c = j.append(4, "four");
    EXPECT_NO_THROW(j.sync(c));
    // `b` was appended before the failed sync started, so that sync covered it: its caller,
    // arriving late, learns of the failure although a sync has succeeded since.
    EXPECT_THROW(j.sync(b), Error);
    EXPECT_NO_THROW(j.sync(ok));  // durable before the failure
    EXPECT_EQ(j.syncs(), 3u);
}

WeightedTile constantTile(Rect r, int w, int h, uint64_t b, uint64_t e, float v) {
    WeightedTile t;
    t.allocate(r, 1, w, h);
    t.sampleBegin = b;
    t.sampleEnd = e;
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = v * float(e - b) * (1 + c);
        t.rgbw[i * 4 + 3] = float(e - b);
        t.count[i] = uint32_t(e - b);
    }
    return t;
}

TEST(EstimatorState, RoundTripsExactlyAndRejectsDamage) {
    job::JobImage a(40, 24);
    for (int p = 0; p < 3; ++p)
        for (Rect r : {Rect{0, 0, 20, 24}, Rect{20, 0, 40, 24}})
            a.add(constantTile(r, 40, 24, p * 4, p * 4 + 4 + (r.x0 ? 4 : 0), 0.5f + p));
    std::string bytes = a.save();
    job::JobImage b;
    b.load(bytes);
    EXPECT_EQ(b.save(), bytes);
    EXPECT_EQ(b.resolve().rgb, a.resolve().rgb);
    EXPECT_EQ(b.estimatedRelMSE(), a.estimatedRelMSE());
    EXPECT_THROW(b.load(bytes.substr(0, bytes.size() - 1)), Error);
    EXPECT_THROW(b.load(bytes + "x"), Error);
    EXPECT_THROW(b.load("nonsense"), Error);
}

TEST(SqliteStore, KeepsJobsAttemptsWorkersAndBlobsAcrossReopen) {
    fs::path db = "sqlite-test.db";
    fs::remove(db);
    fs::remove("sqlite-test.db-wal");
    fs::remove("sqlite-test.db-shm");
    JobRecord r;
    r.id = "job-1";
    r.seq = 7;
    r.spec.set_width(33);
    r.spec.set_target_error(1e-3);
    r.state = v1::JOB_STATE_RUNNING;
    r.error = "it's 'quoted'";
    r.renderSeconds = 1.5;
    r.duplicates = 2;
    r.workerFailures = {{"w-1", 2}};
    r.samplesTotal = 1u << 20;
    {
        SqliteStateStore s(db);
        s.saveJob(r);
        r.state = v1::JOB_STATE_DONE;  // a second save replaces the row
        s.saveJob(r);
        s.saveUnitAttempts("job-1", 5, 2);
        s.saveWorker({"w-1", "box", "0.1", 4, 1 << 30, 12.5});
        s.saveBlob(digestOf("abc"), 1.0);
        s.saveBlob(digestOf("abc"), 2.0);
    }
    SqliteStateStore s(db);
    auto jobs = s.loadJobs();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].seq, 7u);
    EXPECT_EQ(jobs[0].spec.width(), 33);
    EXPECT_EQ(jobs[0].spec.target_error(), 1e-3);
    EXPECT_EQ(jobs[0].state, v1::JOB_STATE_DONE);
    EXPECT_EQ(jobs[0].error, r.error);
    EXPECT_EQ(jobs[0].workerFailures, r.workerFailures);
    EXPECT_EQ(jobs[0].samplesTotal, r.samplesTotal);
    EXPECT_EQ(s.loadUnitAttempts("job-1").at(5), 2);
    ASSERT_EQ(s.loadWorkers().size(), 1u);
    EXPECT_EQ(s.loadWorkers()[0].threads, 4);
    EXPECT_EQ(s.blobCount(), 1u);
}

TEST(SqliteStore, AFileThatIsNotADatabaseIsAClearError) {
    { std::ofstream("not-a.db") << "this is not sqlite, but long enough to be read as a header"; }
    try {
        SqliteStateStore s("not-a.db");
        FAIL() << "opened garbage";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("not-a.db"), std::string::npos) << e.what();
    }
}

class Restart : public CoordinatorTest {
protected:
    // Destroys the coordinator without flush(), as kill -9 would, and starts a new one on
    // the same folder.
    void crashAndRestart() {
        c_.reset();
        start(10s, true);
    }
    // Leases every unit left and completes it with value v; returns the units seen.
    std::set<uint32_t> drain(const std::string& w, float v) {
        std::set<uint32_t> seen;
        v1::LeaseWorkReply l;
        while (lease(w, &l)) {
            EXPECT_TRUE(seen.insert(l.unit().unit()).second);
            EXPECT_TRUE(complete(w, l, v).merged());
        }
        return seen;
    }
    Image result(const std::string& job) {
        std::string bytes;
        uint64_t spp = 0;
        bool final = false;
        EXPECT_TRUE(c_->result(job, false, v1::RESULT_FORMAT_EXR, &bytes, &spp, &final).ok());
        EXPECT_TRUE(final);
        fs::path p = dir_ / "result.exr";
        std::ofstream(p, std::ios::binary) << bytes;
        return readExr(p.string());
    }
};

TEST_F(Restart, AcknowledgedMergesSurviveAndLeasedUnitsAreHandedOutAgain) {
    start(10s, true);
    std::string job = submit(0, 4, 1);  // 2 tiles x 4 passes
    std::string w = worker("w");
    std::set<uint32_t> merged, leasedAtCrash;
    v1::LeaseWorkReply l;
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, 2.0f).merged());
        merged.insert(l.unit().unit());
    }
    ASSERT_TRUE(lease(w, &l));  // leased, never completed: the crash takes it
    leasedAtCrash.insert(l.unit().unit());
    v1::LeaseWorkReply stale = l;
    crashAndRestart();

    v1::JobInfo j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_RUNNING);
    EXPECT_EQ(j.units_done(), 3u);
    // The old lease means nothing to the new coordinator, and a worker must register again.
    v1::CompleteWorkReply rep;
    v1::CompleteWorkRequest late;
    late.set_worker_id(w);
    late.set_lease_id(stale.lease_id());
    late.set_tile_exr(tileFor(stale.unit(), 2.0f));
    EXPECT_EQ(c_->complete(late, &rep).error_code(), grpc::StatusCode::NOT_FOUND);
    std::string w2 = worker("w2");
    std::set<uint32_t> rest = drain(w2, 2.0f);
    EXPECT_EQ(rest.size(), 5u);
    for (uint32_t u : merged) EXPECT_FALSE(rest.count(u)) << "unit " << u << " merged twice";
    for (uint32_t u : leasedAtCrash) EXPECT_TRUE(rest.count(u)) << "leased unit " << u << " lost";
    j = info(job);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(j.units_done(), 8u);
    EXPECT_EQ(j.duplicates_dropped(), 0u);
    Image img = result(job);
    for (float v : img.rgb) EXPECT_FLOAT_EQ(v, 2.0f);
    // Once done, the job's checkpoint and journals are gone, but for the merge state an
    // extension continues from; a further restart lists it done.
    for (const auto& e : fs::directory_iterator(dir_ / "jobs" / job))
        EXPECT_EQ(e.path().filename(), "final.bin");
    crashAndRestart();
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(result(job).rgb, img.rgb);
}

TEST_F(Restart, CheckpointPlusJournalGiveTheSameImageAsNoCrash) {
    start(10s, true);
    std::string job = submit(0, 8, 2);  // 2 tiles x 4 passes, different values per unit
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    int k = 0;
    auto value = [](uint32_t unit) { return 1.0f + float(unit) * 0.25f; };
    for (; k < 3; ++k) {
        ASSERT_TRUE(lease(w, &l));
        complete(w, l, value(l.unit().unit()));
    }
    c_->flush();  // checkpoint with 3 units
    EXPECT_TRUE(fs::exists(dir_ / "jobs" / job / "checkpoint.bin"));
    for (; k < 5; ++k) {
        ASSERT_TRUE(lease(w, &l));
        complete(w, l, value(l.unit().unit()));
    }
    crashAndRestart();  // 3 from the checkpoint, 2 from the journal
    EXPECT_EQ(info(job).units_done(), 5u);
    std::string w2 = worker("w2");
    while (lease(w2, &l)) complete(w2, l, value(l.unit().unit()));
    ASSERT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    Image crashed = result(job);

    // The same units without a crash.
    c_.reset();
    fs::remove_all(dir_);
    start(10s, true);
    std::string job2 = submit(0, 8, 2);
    std::string w3 = worker("w3");
    while (lease(w3, &l)) complete(w3, l, value(l.unit().unit()));
    Image clean = result(job2);
    ASSERT_EQ(crashed.rgb.size(), clean.rgb.size());
    for (size_t i = 0; i < clean.rgb.size(); ++i) EXPECT_FLOAT_EQ(crashed.rgb[i], clean.rgb[i]);
}

TEST_F(Restart, ATornJournalTailCostsOnlyItsUnit) {
    start(10s, true);
    std::string job = submit(0, 4, 1);
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 2; ++i) {
        ASSERT_TRUE(lease(w, &l));
        complete(w, l, 3.0f);
    }
    c_.reset();
    // The crash hit during the write of the second record.
    fs::path jdir = dir_ / "jobs" / job;
    fs::path last;
    for (auto& e : fs::directory_iterator(jdir)) last = std::max(last, e.path());
    fs::resize_file(last, fs::file_size(last) - 7);
    start(10s, true);
    EXPECT_EQ(info(job).units_done(), 1u);
    std::string w2 = worker("w2");
    EXPECT_EQ(drain(w2, 3.0f).size(), 7u);
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    for (float v : result(job).rgb) EXPECT_FLOAT_EQ(v, 3.0f);
}

TEST_F(Restart, TargetErrorJobResumes) {
    start(10s, true);
    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
    s.set_width(64);
    s.set_height(32);
    s.set_spp(16);
    s.set_pass_spp(1);
    s.set_tile_size(32);
    s.set_target_error(1e-3);
    std::string job;
    ASSERT_TRUE(c_->submit(s, &job).ok());
    std::string w = worker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 5; ++i) {
        ASSERT_TRUE(lease(w, &l));
        complete(w, l, 1.0f);
    }
    crashAndRestart();
    EXPECT_EQ(info(job).units_done(), 5u);
    std::string w2 = worker("w2");
    drain(w2, 1.0f);
    // Constant tiles have no variance: every tile stops at the minimum of 4 passes.
    EXPECT_EQ(info(job).state(), v1::JOB_STATE_DONE);
    EXPECT_EQ(info(job).units_done(), 8u);
}

}  // namespace
