// A state folder that cannot be written: results refused meanwhile keep their leases, so
// that the worker's resent result is merged once writes work again instead of its unit being
// rendered a second time.
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <thread>

#include "hostile_fixture.h"
#include "tessera/image.h"

namespace tessera::coord::testing {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::atomic<bool> gFull{false};
std::atomic<bool> gSlow{false};
// A disk whose syncs take until the test lets them end.
int slowSync(int fd) {
    while (gSlow) std::this_thread::sleep_for(1ms);
    return ::fdatasync(fd);
}
int fullDiskSync(int fd) {
    if (gFull) {
        errno = ENOSPC;
        return -1;
    }
    return ::fdatasync(fd);
}

// A job of four units whose first result is refused while the disk is full; then the disk
// works again.
class FullDisk : public HostileTest {
protected:
    struct Refused {
        std::string job, worker;
        v1::LeaseWorkReply lease;
        v1::CompleteWorkRequest result;
    };
    Refused refuseOneResult() {
        opts_.syncFunction = fullDiskSync;
        start();
        Refused r;
        r.job = submitOk(spec(2));
        r.worker = registerWorker("w");
        EXPECT_TRUE(lease(r.worker, &r.lease));
        r.result = resultOf(r.worker, r.lease, tileFor(r.lease.unit(), 0.5f, 1));
        v1::CompleteWorkReply rep;
        gFull = true;
        const grpc::Status st = completeRaw(r.result, &rep);
        gFull = false;
        EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
        EXPECT_NE(st.error_message().find("cannot record"), std::string::npos)
            << st.error_message();
        EXPECT_TRUE(eventually([&] { return !coord_->metrics().storageFailing; }));
        return r;
    }
};

TEST_F(FullDisk, AResultRefusedForAFullDiskIsMergedWhenResent) {
    const Refused refused = refuseOneResult();
    const std::string& id = refused.job;
    const std::string& w = refused.worker;
    const v1::CompleteWorkRequest& r = refused.result;
    v1::LeaseWorkReply l;
    // The same result again, on the same lease: merged, not "already completed".
    v1::CompleteWorkReply rep;
    grpc::Status st = completeRaw(r, &rep);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_TRUE(rep.merged()) << rep.ShortDebugString();
    EXPECT_EQ(job(id).units_done(), 1u);
    // Its unit is not handed out again: the other three are what is left.
    int leased = 0;
    while (lease(w, &l)) {
        ++leased;
        ASSERT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1)).merged());
    }
    EXPECT_EQ(leased, 3);
    EXPECT_EQ(job(id).units_done(), 4u);
    EXPECT_EQ(job(id).duplicates_dropped(), 0u);
}

// A result is merged before its record is synced: when the sync fails, only the bytes that
// were merged count as the resent result, and a checkpoint taken meanwhile keeps the merge.
TEST_F(FullDisk, AResultMergedWhileItsSyncFailedIsKeptAndOnlyItsOwnBytesCountWhenResent) {
    const Refused refused = refuseOneResult();
    const std::string& id = refused.job;
    const v1::LeaseWorkReply& l = refused.lease;
    // Other bytes on the same lease: the merged result stands.
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(resultOf(refused.worker, l, tileFor(l.unit(), 0.9f, 1)), &rep).ok());
    EXPECT_FALSE(rep.merged());
    EXPECT_EQ(rep.note(), "lease already completed");
    // A checkpoint and a kill -9: the merge survives without the worker sending it again.
    coord_->flush();
    start();
    EXPECT_EQ(job(id).units_done(), 1u);
    const std::string again = registerWorker("again");
    renderAll(again);
    ASSERT_TRUE(eventually([&] { return job(id).state() == v1::JOB_STATE_DONE; }));
    EXPECT_EQ(job(id).units_done(), 4u);
    const Image img = readExr((dir_ / "results" / (id + ".exr")).string());
    for (float x : img.rgb) ASSERT_NEAR(x, 0.5f, 1e-5f);
}

// A result is merged before its sync ends; a job cancelled meanwhile keeps its files until
// the sync is over (the checkpointer removes them then), and the worker still hears that
// its result is on disk.
TEST_F(HostileTest, AJobCancelledWhileAResultIsSyncedKeepsItsFilesUntilTheSyncEnds) {
    opts_.syncFunction = slowSync;
    start();
    const std::string id = submitOk(spec(2));
    const std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(w, &l));
    const v1::CompleteWorkRequest r = resultOf(w, l, tileFor(l.unit(), 0.5f, 1));
    gSlow = true;
    v1::CompleteWorkReply rep;
    grpc::Status st;
    std::thread call([&] { st = completeRaw(r, &rep); });
    const fs::path files = dir_ / "jobs" / id;
    const bool merged = eventually([&] { return job(id).units_done() == 1; });
    v1::JobState state{};
    const bool cancelled = coord_->cancel(id, &state).ok();
    // Past two of the checkpointer's half-second rounds: the sync still holds the files.
    std::this_thread::sleep_for(1200ms);
    const bool kept = fs::exists(files);
    gSlow = false;
    call.join();
    ASSERT_TRUE(merged);
    ASSERT_TRUE(cancelled);
    EXPECT_TRUE(kept);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_TRUE(rep.merged()) << rep.ShortDebugString();
    EXPECT_TRUE(eventually([&] { return !fs::exists(files); }));
}

}  // namespace
}  // namespace tessera::coord::testing
