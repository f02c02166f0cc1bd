// A broken or hostile peer cannot hang, poison or exhaust the farm: each case as a peer
// would try it, over raw gRPC (and HTTP) against a coordinator on loopback.
#include <gtest/gtest.h>
#include <httplib.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <thread>

#include "auth.h"
#include "hostile_fixture.h"
#include "http_server.h"
#include "journal.h"
#include "tessera/image.h"

using namespace tessera;
using namespace tessera::coord;
using tessera::coord::testing::HostileTest;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

void expectImage(const fs::path& exr, float v) {
    Image img = readExr(exr.string());
    for (float x : img.rgb) ASSERT_NEAR(x, v, 1e-5f) << exr;
}

// 1. A tile without its filter border used to be merged and then make the estimator throw on
// the tile's real results: the job hung at 16/16 units. Now it is a failed attempt.
TEST_F(HostileTest, ATileWithoutItsBorderIsRefusedAndTheJobFinishes) {
    start();
    std::string id = submitOk(spec(2, 1));
    std::string evil = registerWorker("evil"), good = registerWorker("good");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(evil, &l));
    v1::CompleteWorkReply r = complete(evil, l, tileFor(l.unit(), 0.5f, 0));
    EXPECT_FALSE(r.merged());
    EXPECT_NE(r.note().find("data window"), std::string::npos) << r.note();
    renderAll(good);
    v1::JobInfo j = job(id);
    EXPECT_EQ(j.state(), v1::JOB_STATE_DONE) << j.error();
    EXPECT_EQ(j.failed_attempts(), 1u);
    expectImage(dir_ / "results" / (id + ".exr"), 0.5f);
}

// Without the client's filter facts, the scene's filter still decides a tile's region.
TEST_F(HostileTest, WithoutFilterFactsATilesRegionsMustAgree) {
    start();
    std::string id = submitOk(spec(2, -1));
    std::string w = registerWorker("w");
    std::vector<v1::LeaseWorkReply> ls(4);
    for (auto& l : ls) ASSERT_TRUE(lease(w, &l));
    EXPECT_TRUE(complete(w, ls[0], tileFor(ls[0].unit(), 0.5f, 1)).merged());
    // The same tile's next pass without its border.
    v1::CompleteWorkReply r = complete(w, ls[2], tileFor(ls[2].unit(), 0.5f, 0));
    EXPECT_FALSE(r.merged());
    EXPECT_NE(r.note().find("data window"), std::string::npos) << r.note();
    EXPECT_TRUE(complete(w, ls[1], tileFor(ls[1].unit(), 0.5f, 1)).merged());
    EXPECT_TRUE(complete(w, ls[3], tileFor(ls[3].unit(), 0.5f, 1)).merged());
    renderAll(w);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
}

// 4. Values a render cannot produce are failed attempts of their worker, never merged.
TEST_F(HostileTest, BadPixelValuesAreRefused) {
    opts_.maxAttempts = 100;
    opts_.blocklistAfter = 100;
    start();
    std::string id = submitOk(spec(1, 1));
    std::string w = registerWorker("w");
    const std::vector<std::pair<const char*, std::function<void(WeightedTile&)>>> spoilers = {
        {"R=NaN", [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4] = NAN; }},
        {"W=+inf",
         [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4 + 3] = INFINITY; }},
        {"R=-1e30",
         [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0 + 3, t.tile.y0 + 2) * 4] = -1e30f; }},
        {"W=-1", [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4 + 3] = -1; }},
        {"W=1e9", [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4 + 3] = 1e9f; }},
        {"N=4e9", [](WeightedTile& t) { t.count[t.index(t.tile.x0, t.tile.y0)] = 4000000000u; }},
        {"N in the border",
         [](WeightedTile& t) {
             int x = t.region.x0 < t.tile.x0 ? t.region.x0 : t.region.x1 - 1;
             t.count[t.index(x, t.tile.y0)] = 1;
         }},
        {"invalid > samples", [](WeightedTile& t) { t.invalidSamples = 1u << 30; }},
        // Finite sums whose value per weight (what the merge averages) is beyond float.
        {"R=1e30 at W=1e-10",
         [](WeightedTile& t) {
             float* p = &t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4];
             p[0] = 1e30f;
             p[3] = 1e-10f;
         }},
        {"G=1 at W=0",
         [](WeightedTile& t) {
             float* p = &t.rgbw[t.index(t.tile.x0 + 1, t.tile.y0) * 4];
             p[1] = 1;
             p[3] = 0;
         }},
    };
    for (const auto& [what, spoil] : spoilers) {
        v1::LeaseWorkReply l;
        ASSERT_TRUE(lease(w, &l));
        v1::CompleteWorkReply r = complete(w, l, tileFor(l.unit(), 0.25f, 1, spoil));
        EXPECT_FALSE(r.merged()) << what;
        EXPECT_FALSE(r.note().empty()) << what;
    }
    EXPECT_EQ(job(id).failed_attempts(), spoilers.size());
    renderAll(w, 0.25f);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    expectImage(dir_ / "results" / (id + ".exr"), 0.25f);
}

// A filter with negative lobes makes negative sums legitimate; non-finite values never are.
TEST_F(HostileTest, NegativeSumsPassOnlyWithANegativeLobedFilter) {
    start();
    v1::JobSpec s = spec(1, 1);
    // The coordinator takes the filter from the scene file: one with a Mitchell filter.
    *s.mutable_manifest()->mutable_scene()->mutable_digest() =
        farm::toProto(upload(sceneWith(1, /*negativeLobes=*/true)));
    std::string id = submitOk(s);
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    auto negative = [](WeightedTile& t) { t.rgbw[t.index(t.region.x0, t.region.y0) * 4] = -0.05f; };
    EXPECT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1, negative)).merged());
    ASSERT_TRUE(lease(w, &l));
    auto nan = [](WeightedTile& t) { t.rgbw[t.index(t.tile.x0, t.tile.y0) * 4 + 1] = NAN; };
    EXPECT_FALSE(complete(w, l, tileFor(l.unit(), 0.5f, 1, nan)).merged());
    EXPECT_EQ(job(id).failed_attempts(), 1u);
}

// 7. Only the worker a lease was handed to can complete or fail it.
TEST_F(HostileTest, AnotherWorkerCannotVoidALease) {
    start();
    std::string id = submitOk(spec(1, 1));
    std::string holder = registerWorker("holder"), other = registerWorker("other");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(holder, &l));
    EXPECT_TRUE(std::regex_match(l.lease_id(), std::regex("l-[0-9a-f]{32}"))) << l.lease_id();
    v1::CompleteWorkRequest r;
    r.set_worker_id(other);
    r.set_lease_id(l.lease_id());
    r.set_error("pretend it failed");
    v1::CompleteWorkReply rep;
    EXPECT_EQ(completeRaw(r, &rep).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    r.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
    EXPECT_EQ(completeRaw(r, &rep).error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_TRUE(complete(holder, l, tileFor(l.unit(), 0.5f, 1)).merged());
    EXPECT_EQ(job(id).failed_attempts(), 0u);
    // Ids are not sequential: two leases share no more than their prefix.
    v1::LeaseWorkReply l2;
    ASSERT_TRUE(lease(holder, &l2));
    EXPECT_NE(l.lease_id().substr(2, 8), l2.lease_id().substr(2, 8));
}

// 2. One job's merge buffers, and all jobs' together, are bounded; cancelled jobs free theirs.
TEST_F(HostileTest, MemoryIsBoundedPerJobAndInAllAndFreedOnCancel) {
    const uint64_t oneJob = jobMemoryBytes(spec());
    opts_.limits.maxMemory = oneJob * 2 + oneJob / 2;  // two such jobs, not three
    opts_.limits.maxJobMemory = oneJob;
    start();
    std::string id;
    v1::JobSpec big = spec();
    big.set_width(128);
    grpc::Status st = submit(big, &id);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("--max-job-memory"), std::string::npos) << st.error_message();
    std::string a = submitOk(spec()), b = submitOk(spec());
    st = submit(spec(), &id);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("--max-memory"), std::string::npos) << st.error_message();
    // Merge into a, cancel it: its buffers go and a new job fits; a's merge stays fetchable.
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_EQ(l.unit().job_id(), a);
    ASSERT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1)).merged());
    EXPECT_EQ(coord_->metrics().bufferBytesReserved, 2 * oneJob);
    v1::JobState state;
    ASSERT_TRUE(coord_->cancel(a, &state).ok());
    EXPECT_EQ(coord_->metrics().bufferBytesReserved, oneJob);
    for (int i = 0; i < 20; ++i) {  // submit and cancel, again and again
        std::string c = submitOk(spec());
        ASSERT_TRUE(coord_->cancel(c, &state).ok());
    }
    EXPECT_EQ(coord_->metrics().bufferBytesReserved, oneJob);
    v1::FetchResultRequest fr;
    fr.set_job_id(a);
    fr.set_partial(true);
    auto c = ctx();
    auto reader = client_->FetchResult(c.get(), fr);
    v1::FetchResultReply chunk;
    std::string bytes;
    while (reader->Read(&chunk)) bytes += chunk.data();
    ASSERT_TRUE(reader->Finish().ok());
    EXPECT_GT(bytes.size(), 100u);
}

// 3. Strings a client sets are bounded, and listings come in pages.
TEST_F(HostileTest, LongStringsAreRefusedAndListingsArePaged) {
    start();
    v1::JobSpec s = spec();
    s.set_name(std::string(1 << 20, 'x'));
    std::string id;
    EXPECT_EQ(submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    s.set_name("a\x1b[2Jname");
    EXPECT_EQ(submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    s.set_name("ok");
    s.set_integrator(std::string(1000, 'i'));
    EXPECT_EQ(submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    v1::RegisterWorkerRequest rr;
    rr.set_name(std::string(100000, 'w'));
    v1::RegisterWorkerReply rrep;
    auto c = ctx();
    EXPECT_EQ(worker_->RegisterWorker(c.get(), rr, &rrep).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    // A worker's failure message is cut, not stored whole.
    std::string job1 = submitOk(spec(1));
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    v1::CompleteWorkRequest fail;
    fail.set_worker_id(w);
    fail.set_lease_id(l.lease_id());
    fail.set_error(std::string(10 << 20, 'e'));
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(fail, &rep).ok());
    for (int i = 0; i < 4; ++i) submitOk(spec());
    std::vector<std::string> seen;
    v1::ListJobsRequest req;
    req.set_page_size(2);
    int pages = 0;
    do {
        v1::ListJobsReply page;
        auto cc = ctx();
        ASSERT_TRUE(client_->ListJobs(cc.get(), req, &page).ok());
        EXPECT_LE(page.jobs_size(), 2);
        for (auto& j : page.jobs()) seen.push_back(j.job_id());
        req.set_page_token(page.next_page_token());
        ++pages;
    } while (!req.page_token().empty());
    EXPECT_EQ(seen.size(), 5u);
    EXPECT_EQ(pages, 3);
    EXPECT_EQ(seen[0], job1);
}

// 10. Manifest paths are canonical relative paths of printable characters.
TEST_F(HostileTest, ManifestPathsMustBeCanonical) {
    start();
    Digest mesh = upload("v 0 0 0\n");
    auto with = [&](std::vector<std::string> paths) {
        v1::JobSpec s = spec();
        for (auto& p : paths) {
            auto* f = s.mutable_manifest()->add_files();
            f->set_path(p);
            *f->mutable_digest() = farm::toProto(mesh);
        }
        std::string id;
        return submit(s, &id);
    };
    EXPECT_TRUE(with({"meshes/back.obj"}).ok());
    for (std::vector<std::string> bad :
         {std::vector<std::string>{std::string("meshes/back.obj\0.png", 20)},
          {"meshes/b\nack.obj"},
          {"meshes/back.obj", "meshes//back.obj"},
          {"meshes/./back.obj"},
          {"meshes/"},
          {"../back.obj"},
          {"/etc/passwd"},
          {std::string(300, 'a') + "/x.obj"}}) {
        grpc::Status st = with(bad);
        EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad.back().size();
    }
}

// 5. A damaged checkpoint is never trusted: the job re-renders and ends with the right image.
TEST_F(HostileTest, ADamagedCheckpointIsRenderedAgainNeverFinishedWrong) {
    start();
    std::string id = submitOk(spec(4));
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 4; ++i) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1)).merged());
    }
    coord_->flush();
    fs::path cp = dir_ / "jobs" / id / "checkpoint.bin";
    ASSERT_TRUE(fs::exists(cp));
    {
        std::fstream f(cp, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(fs::file_size(cp) - 100));
        char c = 0;
        f.read(&c, 1);
        f.seekp(std::streamoff(fs::file_size(cp) - 100));
        f.put(char(c ^ 0x40));  // one pixel sum changed
    }
    start();
    EXPECT_EQ(job(id).units_done(), 0u);  // all four units again
    std::string w2 = registerWorker("w2");
    int renders = 0;
    while (lease(w2, &l)) {
        ASSERT_TRUE(complete(w2, l, tileFor(l.unit(), 0.5f, 1)).merged());
        ++renders;
    }
    EXPECT_EQ(renders, 8);
    ASSERT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    expectImage(dir_ / "results" / (id + ".exr"), 0.5f);
}

// 12b. A damaged record in the middle of a journal costs only that record's unit.
TEST_F(HostileTest, ADamagedJournalRecordCostsOnlyItsUnit) {
    start();
    std::string id = submitOk(spec(4));
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 6; ++i) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1)).merged());
    }
    stop();
    fs::path journal;
    for (auto& e : fs::directory_iterator(dir_ / "jobs" / id))
        if (e.path().filename().string().rfind("journal-", 0) == 0 && fs::file_size(e.path()) > 0)
            journal = e.path();
    ASSERT_FALSE(journal.empty());
    {
        // A byte in the third record's payload (records are about equally long).
        std::fstream f(journal, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(fs::file_size(journal) * 5 / 12));
        f.put('\x55');
        f.put('\xaa');
    }
    start();
    EXPECT_EQ(job(id).units_done(), 5u);
    int renders = 0;
    std::string w2 = registerWorker("w2");
    while (lease(w2, &l)) {
        ASSERT_TRUE(complete(w2, l, tileFor(l.unit(), 0.5f, 1)).merged());
        ++renders;
    }
    EXPECT_EQ(renders, 3);
    expectImage(dir_ / "results" / (id + ".exr"), 0.5f);
}

// 11. What a killed coordinator left of an upload is removed at the next start.
TEST_F(HostileTest, PartialUploadsAreRemovedAtStart) {
    start();
    const std::string sha(64, 'a');
    const fs::path stale = dir_ / "blobs" / (sha + ".tmp.4242.1");
    std::ofstream(stale) << "half a blob";
    std::ofstream(dir_ / "tmp" / "partial-job-1-1.exr") << "half an image";
    // A stream cut in the middle leaves nothing either.
    {
        v1::UploadBlobsReply rep;
        auto c = ctx();
        auto w = client_->UploadBlobs(c.get(), &rep);
        v1::UploadBlobsRequest m;
        m.mutable_digest()->set_sha256(std::string(64, 'b'));
        m.mutable_digest()->set_size_bytes(1000);
        m.set_data("only a part");
        w->Write(m);
        c->TryCancel();
        w->Finish();
    }
    start();
    EXPECT_FALSE(fs::exists(stale));
    EXPECT_FALSE(fs::exists(dir_ / "tmp" / "partial-job-1-1.exr"));
    for (auto& e : fs::directory_iterator(dir_ / "blobs"))
        EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

// 6. A disk that fails for a while: no units go out meanwhile, status and metrics say why,
// and merges resume as soon as writes succeed again.
std::atomic<bool> gDiskFails{false};
int flakySync(int fd) {
    if (gDiskFails) {
        errno = EIO;
        return -1;
    }
    return ::fdatasync(fd);
}

TEST_F(HostileTest, AFailingDiskStallsTheFarmOnlyWhileItFails) {
    opts_.syncFunction = flakySync;
    start();
    std::string id = submitOk(spec(2));
    std::string w = registerWorker("w");
    v1::LeaseWorkReply l, l2;
    ASSERT_TRUE(lease(w, &l));
    ASSERT_TRUE(lease(w, &l2));
    gDiskFails = true;
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(l.lease_id());
    r.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
    v1::CompleteWorkReply rep;
    EXPECT_EQ(completeRaw(r, &rep).error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_NE(job(id).storage_error().find("Input/output error"), std::string::npos)
        << job(id).storage_error();
    EXPECT_TRUE(coord_->metrics().storageFailing);
    v1::LeaseWorkReply none;
    EXPECT_FALSE(lease(w, &none, 200));  // the worker waits instead of rendering
    // The second lease's result waits too; both leases are kept for the retry.
    r.set_lease_id(l2.lease_id());
    r.set_tile_exr(encodeTileExr(tileFor(l2.unit(), 0.5f, 1)));
    EXPECT_EQ(completeRaw(r, &rep).error_code(), grpc::StatusCode::UNAVAILABLE);
    std::string other;
    EXPECT_EQ(submit(spec(), &other).error_code(), grpc::StatusCode::UNAVAILABLE);
    gDiskFails = false;
    ASSERT_TRUE(eventually([&] { return !coord_->metrics().storageFailing; }));
    EXPECT_TRUE(job(id).storage_error().empty());
    ASSERT_TRUE(completeRaw(r, &rep).ok());
    EXPECT_TRUE(rep.merged());
    // The first refused result kept its lease too: sent again, it is merged.
    r.set_lease_id(l.lease_id());
    r.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
    ASSERT_TRUE(completeRaw(r, &rep).ok());
    EXPECT_TRUE(rep.merged());
    renderAll(w);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE) << job(id).error();
    expectImage(dir_ / "results" / (id + ".exr"), 0.5f);
}

// 8. A host name is not loopback because of its spelling: its addresses decide.
TEST(Loopback, NamesAreResolvedAndBoundAddressesChecked) {
    auto fake = [](std::vector<std::string> a) { return [a](const std::string&) { return a; }; };
    EXPECT_FALSE(isLoopbackAddress("127.farm.test:7411", fake({"10.1.2.3"})));
    EXPECT_FALSE(isLoopbackAddress("127.farm.test:7411", fake({"127.0.0.1", "10.1.2.3"})));
    EXPECT_FALSE(isLoopbackAddress("127.farm.test:7411", fake({})));  // does not resolve
    EXPECT_TRUE(isLoopbackAddress("box:7411", fake({"127.0.0.1", "::1"})));
    EXPECT_TRUE(isLoopbackAddress("127.0.0.1:0"));
    EXPECT_TRUE(isLoopbackAddress("[::1]:7411"));
    EXPECT_TRUE(isLoopbackAddress("localhost:7411"));
    EXPECT_TRUE(isLoopbackAddress("unix:/tmp/s"));
    EXPECT_FALSE(isLoopbackAddress("0.0.0.0:7411"));
    EXPECT_FALSE(isLoopbackAddress("[::]:7411"));
    EXPECT_FALSE(isLoopbackAddress(":7411"));
    EXPECT_FALSE(isLoopbackAddress("127.farm.test.invalid:7411"));
    EXPECT_TRUE(isLoopbackIp("::ffff:127.0.0.1"));
    EXPECT_FALSE(isLoopbackIp("::ffff:10.0.0.1"));
    const std::string tcp =
        "  sl  local_address rem_address   st\n"
        "   0: 0100007F:1CF3 00000000:0000 0A 00000000:00000000 00:00000000 00000000\n"
        "   1: 00000000:1CF3 00000000:0000 0A 00000000:00000000 00:00000000 00000000\n"
        "   2: 0100007F:1CF4 00000000:0000 0A 00000000:00000000 00:00000000 00000000\n"
        "   3: 0100007F:1CF3 0100007F:9C40 01 00000000:00000000 00:00000000 00000000\n";
    const std::string tcp6 =
        "  sl  local_address rem_address   st\n"
        "   0: 00000000000000000000000001000000:1CF3 00000000000000000000000000000000:0000 0A\n";
    EXPECT_EQ(listeningAddresses(7411, tcp, tcp6),
              (std::vector<std::string>{"127.0.0.1", "0.0.0.0", "::1"}));
}

// 9. Without tokens the HTTP side answers only requests for its loopback names.
TEST_F(HostileTest, HttpChecksHostAndOrigin) {
    start();
    std::string id = submitOk(spec());
    auto http = startHttpServer(*coord_, "127.0.0.1:0", Authenticator::off(), ServerTls{});
    httplib::Client cli("127.0.0.1", http->port());
    auto res = cli.Get("/api/jobs");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200);
    res = cli.Get("/api/jobs", {{"Host", "attacker.example"}});
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    res = cli.Get("/", {{"Host", "attacker.example:" + std::to_string(http->port())}});
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    res = cli.Get("/api/jobs", {{"Host", "localhost:" + std::to_string(http->port() + 1)}});
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    const std::string prio = "/api/jobs/" + id + "/priority";
    res = cli.Post(prio, {{"Origin", "http://attacker.example"}}, "{\"priority\": 3}",
                   "application/json");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    EXPECT_EQ(job(id).priority(), 0);
    res = cli.Post(prio, {{"Origin", "http://127.0.0.1:" + std::to_string(http->port())}},
                   "{\"priority\": 3}", "application/json");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 200) << res->body;
    EXPECT_EQ(job(id).priority(), 3);
    // Pages over HTTP too.
    submitOk(spec());
    res = cli.Get("/api/jobs?limit=1");
    ASSERT_TRUE(res);
    EXPECT_NE(res->body.find("\"next_page_token\":\"1\""), std::string::npos) << res->body;
    http->stop();
}

TEST(HostCheck, ParsesHostsAndPorts) {
    std::vector<std::string> ok{"localhost", "127.0.0.1", "::1"};
    EXPECT_EQ(checkHostHeader("127.0.0.1:80", "", ok, 80), "");
    EXPECT_EQ(checkHostHeader("LOCALHOST", "", ok, 80), "");
    EXPECT_EQ(checkHostHeader("[::1]:80", "http://localhost:80", ok, 80), "");
    EXPECT_NE(checkHostHeader("[::1]:81", "", ok, 80), "");
    EXPECT_NE(checkHostHeader("127.0.0.1:8x", "", ok, 80), "");
    EXPECT_NE(checkHostHeader("", "", ok, 80), "");
    EXPECT_NE(checkHostHeader("localhost:80", "null", ok, 80), "");
    EXPECT_NE(checkHostHeader("localhost:80", "http://localhost.attacker:80", ok, 80), "");
}

}  // namespace
