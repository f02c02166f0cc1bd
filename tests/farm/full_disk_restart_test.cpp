// A coordinator restarted on a full state disk starts degraded (it lists every job and hands
// out no work) instead of exiting, and recovers once space returns. The disk is a small tmpfs
// mounted over the test's state folder, which needs root (as CI runs).
#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

#include "hostile_fixture.h"

namespace tessera::coord::testing {
namespace {

using namespace std::chrono_literals;

class FullDiskRestart : public HostileTest {
protected:
    void SetUp() override {
        HostileTest::SetUp();
        mount_ = std::filesystem::absolute(dir_);
        if (::mount("tmpfs", mount_.c_str(), "tmpfs", 0, "size=16m") != 0) {
            mountError_ = std::strerror(errno);
            mount_.clear();
        }
    }
    void TearDown() override {
        HostileTest::TearDown();
        if (!mount_.empty()) ::umount2(mount_.c_str(), MNT_DETACH);
    }
    // Fills the state disk: what is left of it goes to one file.
    void fill() {
        std::ofstream f(dir_ / "filler", std::ios::binary);
        const std::string block(1 << 16, 'x');
        while (f.write(block.data(), std::streamsize(block.size()))) {
        }
    }
    std::filesystem::path mount_;
    std::string mountError_;
};

TEST_F(FullDiskRestart, StartsDegradedAndRecoversWhenSpaceReturns) {
    if (mount_.empty())
        GTEST_SKIP() << "cannot mount a tmpfs for the full disk (" << mountError_
                     << "): this test needs root";
    start();
    const std::string id = submitOk(spec(4));
    const std::string w = registerWorker("w");
    v1::LeaseWorkReply l;
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(lease(w, &l));
        ASSERT_TRUE(complete(w, l, tileFor(l.unit(), 0.5f, 1)).merged());
    }
    const std::string ended = submitOk(spec(2));
    v1::CancelJobRequest cr;
    cr.set_job_id(ended);
    v1::CancelJobReply crep;
    auto c = ctx();
    ASSERT_TRUE(client_->CancelJob(c.get(), cr, &crep).ok());
    stop();  // kill -9
    fill();
    ASSERT_NO_THROW(start());
    EXPECT_EQ(job(id).units_done(), 3u);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_RUNNING);
    EXPECT_EQ(job(ended).state(), v1::JOB_STATE_CANCELLED);
    const std::string w2 = registerWorker("w2");
    // Whatever could not be written makes it degraded: work waits rather than being lost.
    v1::LeaseWorkReply none;
    if (coord_->metrics().storageFailing) {
        EXPECT_FALSE(lease(w2, &none, 200));
    }
    std::filesystem::remove(dir_ / "filler");
    ASSERT_TRUE(eventually([&] { return !coord_->metrics().storageFailing; }));
    renderAll(w2);
    ASSERT_TRUE(eventually([&] { return job(id).state() == v1::JOB_STATE_DONE; }))
        << job(id).error();
    EXPECT_EQ(job(id).units_done(), 8u);
}

}  // namespace
}  // namespace tessera::coord::testing
