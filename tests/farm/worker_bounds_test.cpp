// What one worker may hold, driven through raw gRPC as a broken or greedy peer would: nothing
// once it deregistered (until it registers again), and leases bounded by its declared render
// threads and by what it merged over the last lease TTL.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <future>
#include <thread>
#include <vector>

#include "hostile_fixture.h"
#include "scheduling.h"

namespace tessera::coord::testing {
namespace {

class WorkerBounds : public HostileTest {
protected:
    grpc::Status leaseRaw(const std::string& w, uint32_t maxUnits, v1::LeaseWorkReply* out,
                          uint32_t waitMs = 0) {
        v1::LeaseWorkRequest r;
        r.set_worker_id(w);
        r.set_wait_ms(waitMs);
        r.set_max_units(maxUnits);
        *out = v1::LeaseWorkReply();
        auto c = ctx();
        return worker_->LeaseWork(c.get(), r, out);
    }
    // The units of a LeaseWork reply, each as a reply of its own.
    static std::vector<v1::LeaseWorkReply> split(const v1::LeaseWorkReply& r) {
        std::vector<v1::LeaseWorkReply> out;
        if (!r.has_work()) return out;
        v1::LeaseWorkReply first = r;
        first.clear_more();
        out.push_back(first);
        for (const v1::LeasedUnit& m : r.more()) {
            v1::LeaseWorkReply one;
            one.set_has_work(true);
            one.set_lease_id(m.lease_id());
            *one.mutable_unit() = m.unit();
            out.push_back(one);
        }
        return out;
    }
    // Leases as many as the worker is given, up to `calls` calls of 1,024 each.
    std::vector<v1::LeaseWorkReply> grab(const std::string& w, int calls = 8) {
        std::vector<v1::LeaseWorkReply> held;
        for (int k = 0; k < calls; ++k) {
            v1::LeaseWorkReply out;
            EXPECT_TRUE(leaseRaw(w, 1024, &out).ok());
            for (auto& l : split(out)) held.push_back(std::move(l));
        }
        return held;
    }
    // Merges the unit; with `want`, the reply's next units are appended to `held`.
    void completeAndTake(const std::string& w, const v1::LeaseWorkReply& l, uint32_t want,
                         std::vector<v1::LeaseWorkReply>* held) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(encodeTileExr(tileFor(l.unit(), 0.5f, 1)));
        r.set_want_units(want);
        v1::CompleteWorkReply rep;
        ASSERT_TRUE(completeRaw(r, &rep).ok());
        ASSERT_TRUE(rep.merged()) << rep.note();
        for (auto& n : split(rep.next())) held->push_back(std::move(n));
    }
    grpc::Status deregister(const std::string& w) {
        v1::DeregisterWorkerRequest r;
        r.set_worker_id(w);
        v1::DeregisterWorkerReply rep;
        auto c = ctx();
        return worker_->DeregisterWorker(c.get(), r, &rep);
    }
};

TEST_F(WorkerBounds, ADeregisteredWorkerGetsNoLeasesUntilItRegistersAgain) {
    start();
    const std::string id = submitOk(spec(4));  // 2 tiles x 4 passes
    const std::string w = registerWorker("w");
    v1::LeaseWorkReply held;
    ASSERT_TRUE(lease(w, &held));
    ASSERT_TRUE(deregister(w).ok());
    EXPECT_EQ(job(id).units_leased(), 0u) << "its lease went back to the queue";

    v1::LeaseWorkReply after;
    const grpc::Status st = leaseRaw(w, 4, &after);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message();
    EXPECT_NE(st.error_message().find("deregistered"), std::string::npos) << st.error_message();
    EXPECT_FALSE(after.has_work());
    EXPECT_EQ(job(id).units_leased(), 0u);
    // Nor does a result's reply carry units for it; the result itself came too late.
    v1::CompleteWorkRequest r;
    r.set_worker_id(w);
    r.set_lease_id(held.lease_id());
    r.set_tile_exr(encodeTileExr(tileFor(held.unit(), 0.5f, 1)));
    r.set_want_units(4);
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(r, &rep).ok());
    EXPECT_FALSE(rep.merged());
    EXPECT_FALSE(rep.next().has_work());
    EXPECT_EQ(job(id).units_leased(), 0u);

    // Registered again (a new id), it works as any worker does.
    const std::string again = registerWorker("w");
    renderAll(again);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE);
}

TEST_F(WorkerBounds, AOneThreadWorkerHoldsAFewLeasesUntilItMergesMore) {
    start();
    const std::string id = submitOk(spec(2048));  // 2 tiles x 2048 passes
    const std::string w = registerWorker("one", 1);
    std::vector<v1::LeaseWorkReply> held = grab(w);
    const size_t floor = kLeasesPerThread;
    EXPECT_EQ(held.size(), floor) << "however many it asks for";
    EXPECT_EQ(job(id).units_leased(), floor);
    // Past its bound it gets nothing more, neither from LeaseWork nor with a result...
    v1::LeaseWorkReply none;
    ASSERT_TRUE(leaseRaw(w, 1, &none).ok());
    EXPECT_FALSE(none.has_work());
    // ...until it returns some: one merged, one more.
    const v1::LeaseWorkReply first = held.front();
    held.erase(held.begin());
    completeAndTake(w, first, 1024, &held);
    EXPECT_EQ(held.size(), floor);
    // What it merges over a lease TTL raises the bound: a worker of fast units is kept busy.
    uint32_t merged = 1;
    while (merged < 40) {
        const v1::LeaseWorkReply l = held.front();
        held.erase(held.begin());
        completeAndTake(w, l, 1024, &held);
        ++merged;
        EXPECT_LE(held.size(), std::max<size_t>(floor, merged));
    }
    EXPECT_GT(held.size(), floor);
    EXPECT_EQ(job(id).units_leased(), held.size());
}

TEST_F(WorkerBounds, AWorkerAtItsBoundIsAnsweredOnceItReturnsALease) {
    start();
    submitOk(spec(64));
    const std::string w = registerWorker("one", 1);
    std::vector<v1::LeaseWorkReply> held = grab(w);
    ASSERT_EQ(held.size(), size_t(kLeasesPerThread));
    // A long poll at the bound waits for room, not for its whole wait.
    auto polled = std::async(std::launch::async, [&] {
        v1::LeaseWorkReply out;
        EXPECT_TRUE(leaseRaw(w, 1, &out, 25000).ok());
        return out.has_work();
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::vector<v1::LeaseWorkReply> none;
    completeAndTake(w, held.front(), 0, &none);
    EXPECT_TRUE(polled.get());
}

TEST_F(WorkerBounds, ManyThreadsGetManyLeasesUpToTheCap) {
    start();
    submitOk(spec(2048));
    EXPECT_EQ(grab(registerWorker("eight", 8), 8).size(), 8u * kLeasesPerThread);
    EXPECT_EQ(grab(registerWorker("huge", 1u << 20), 8).size(), size_t(kMaxLeasesPerWorker));
}

TEST(LeaseBound, ThreadsGiveTheFloorMergesRaiseItTheCapHolds) {
    EXPECT_EQ(leaseBound(1, 0), kLeasesPerThread);
    EXPECT_EQ(leaseBound(0, 0), kLeasesPerThread);  // an undeclared thread count counts one
    EXPECT_EQ(leaseBound(-5, 0), kLeasesPerThread);
    EXPECT_EQ(leaseBound(8, 3), 8 * kLeasesPerThread);
    EXPECT_EQ(leaseBound(1, 100.5), 100u);
    EXPECT_EQ(leaseBound(1, 1e9), kMaxLeasesPerWorker);
    EXPECT_EQ(leaseBound(int64_t(1) << 40, 0), kMaxLeasesPerWorker);
    EXPECT_EQ(leaseBound(2, std::nan("")), 2 * kLeasesPerThread);
}

TEST(RecentCount, CountsWhatCameInOverAboutTheLastWindow) {
    using namespace std::chrono_literals;
    const auto t0 = RecentCount::Clock::now();
    RecentCount c(t0);
    EXPECT_EQ(c.within(0, 10s, t0), 0);
    EXPECT_EQ(c.within(30, 10s, t0 + 5s), 30);  // all of it within the window
    // A window later the previous one still counts for the part the window covers.
    EXPECT_DOUBLE_EQ(c.within(40, 10s, t0 + 10s), 40);
    EXPECT_DOUBLE_EQ(c.within(40, 10s, t0 + 15s), 20);
    EXPECT_DOUBLE_EQ(c.within(44, 10s, t0 + 19s), 8);
    // Nothing for long: what came in since the last roll (4 over 49 s) is spread over the
    // time between, and fades.
    EXPECT_DOUBLE_EQ(c.within(44, 10s, t0 + 59s), 4.0 * 10 / 49);
    EXPECT_DOUBLE_EQ(c.within(44, 10s, t0 + 70s), 0);
}

TEST(WorkerRegistryOffline, AWorkerGoesOfflineOnceWhenStoppedOrSilent) {
    using namespace std::chrono_literals;
    WorkerRegistry reg(10s);
    const auto t0 = WorkerRegistry::Clock::now();
    WorkerRecord a, b;
    a.id = "a";
    b.id = "b";
    reg.add(a, t0);
    reg.add(b, t0);
    EXPECT_TRUE(reg.wentOffline(t0 + 1s).empty());
    reg.find("a")->stopped = true;
    EXPECT_EQ(reg.wentOffline(t0 + 2s), std::vector<std::string>{"a"});
    EXPECT_TRUE(reg.wentOffline(t0 + 3s).empty());
    EXPECT_EQ(reg.wentOffline(t0 + 11s), std::vector<std::string>{"b"});
    reg.touch("b", t0 + 12s);
    EXPECT_TRUE(reg.wentOffline(t0 + 13s).empty());
    EXPECT_EQ(reg.wentOffline(t0 + 30s), std::vector<std::string>{"b"});
    EXPECT_FALSE(reg.takesWork("a")) << "a deregistered worker takes no work";
    EXPECT_TRUE(reg.takesWork("b"));
}

}  // namespace
}  // namespace tessera::coord::testing
