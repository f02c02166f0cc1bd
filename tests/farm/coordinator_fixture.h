// The in-process coordinator fixture shared by the farm's unit tests: a coordinator on a
// per-test state folder, synthetic workers and constant-valued tiles (no renderer).
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "coordinator.h"
#include "fleet.h"
#include "sqlite_store.h"
#include "tessera/digest.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord::testing {

using namespace std::chrono_literals;

// Test access to the fleet's tables: a lease as it stands (empty when it is not active), and
// a new deadline for an active one.
inline LeaseTable::Lease leaseOf(const Fleet& fleet, const std::string& id) {
    LeaseTable::Lease l;
    LeaseTable::Ended e;
    fleet.find(id, &l, &e);
    return l;
}
inline void setDeadline(Fleet& fleet, const std::string& id, LeaseTable::Clock::time_point t) {
    fleet.change([&](WorkerRegistry&, LeaseTable& leases) { leases.find(id)->deadline = t; });
}

// A tile whose every pixel holds value `v` per sample, for the unit's rectangle and range.
inline std::string constantTile(const v1::WorkUnit& u, float v) {
    WeightedTile t;
    Rect r = farm::fromProto(u.tile());
    t.allocate(r, 0, u.width(), u.height());
    t.sampleBegin = u.sample_begin();
    t.sampleEnd = u.sample_end();
    float n = float(u.sample_end() - u.sample_begin());
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = v * n;
        t.rgbw[i * 4 + 3] = n;
        t.count[i] = uint32_t(n);
    }
    return encodeTileExr(t);
}

class CoordinatorTest : public ::testing::Test {
protected:
    // The jobs' scene file: the coordinator takes their filter from it, a box of radius 0.5,
    // whose tiles have no border (constantTile).
    static inline const std::string kScene =
        "<scene>\n  <camera type=\"perspective\">\n    <rfilter type=\"box\"/>\n  "
        "</camera>\n</scene>\n";

    void SetUp() override {
        dir_ = std::filesystem::path("coord-test") /
               ::testing::UnitTest::GetInstance()->current_test_info()->name();
        std::filesystem::remove_all(dir_);
    }
    // `sqlite`: the persistent store under the test's folder (restart() reopens it).
    void start(std::chrono::milliseconds ttl = 10s, bool sqlite = false) {
        CoordinatorOptions o;
        o.stateDir = dir_;
        o.leaseTtl = ttl;
        o.checkpointEvery = std::chrono::hours(1);  // tests checkpoint with flush()
        o.unitSeconds = unitSeconds_;
        o.maxEndedLeases = maxEndedLeases_;
        o.retention = retention_;
        std::unique_ptr<StateStore> store;
        std::filesystem::create_directories(dir_);
        if (sqlite)
            store = std::make_unique<SqliteStateStore>(dir_ / "tessera.db");
        else
            store = std::make_unique<MemoryStateStore>();
        c_ = std::make_unique<Coordinator>(o, std::move(store));
        scene_ = digestOf(kScene);
        c_->blobs().put(scene_, kScene);
    }
    // A 64x32 job: tiles of 32 → 2 tiles; spp/passSpp passes.
    std::string submit(int priority = 0, uint64_t spp = 4, uint64_t passSpp = 1, int w = 64,
                       int h = 32) {
        v1::JobSpec s;
        s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
        s.set_width(w);
        s.set_height(h);
        s.set_spp(spp);
        s.set_pass_spp(passSpp);
        s.set_tile_size(32);
        s.set_priority(priority);
        s.set_integrator_name("test");
        std::string id;
        grpc::Status st = c_->submit(s, &id);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    }
    // `threads`: the render threads it declares, which bound the leases it may hold before it
    // merged any (leaseBound).
    std::string worker(const std::string& name, int threads = 0) {
        v1::RegisterWorkerRequest r;
        r.set_name(name);
        r.set_threads(threads);
        v1::RegisterWorkerReply rep;
        EXPECT_TRUE(c_->registerWorker(r, &rep).ok());
        return rep.worker_id();
    }
    bool lease(const std::string& w, v1::LeaseWorkReply* out) {
        *out = v1::LeaseWorkReply();
        EXPECT_TRUE(c_->lease(w, 0ms, out).ok());
        return out->has_work();
    }
    // The units of a (multi-unit) LeaseWork reply as single-lease replies, first one first.
    static std::vector<v1::LeaseWorkReply> splitUnits(const v1::LeaseWorkReply& r) {
        std::vector<v1::LeaseWorkReply> out;
        if (!r.has_work()) return out;
        v1::LeaseWorkReply first = r;
        first.clear_more();
        out.push_back(first);
        for (const v1::LeasedUnit& m : r.more()) {
            v1::LeaseWorkReply one;
            one.set_has_work(true);
            one.set_lease_id(m.lease_id());
            one.set_deadline_unix(m.deadline_unix());
            *one.mutable_unit() = m.unit();
            out.push_back(one);
        }
        return out;
    }
    static std::string tileFor(const v1::WorkUnit& u, float v) { return constantTile(u, v); }
    // `seconds`: the render time the worker reports (0: none).
    v1::CompleteWorkReply complete(const std::string& w, const v1::LeaseWorkReply& l, float v,
                                   double seconds = 0) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(tileFor(l.unit(), v));
        r.set_render_seconds(seconds);
        v1::CompleteWorkReply rep;
        EXPECT_TRUE(c_->complete(r, &rep).ok());
        return rep;
    }
    v1::CompleteWorkReply fail(const std::string& w, const v1::LeaseWorkReply& l,
                               const std::string& msg) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_error(msg);
        v1::CompleteWorkReply rep;
        EXPECT_TRUE(c_->complete(r, &rep).ok());
        return rep;
    }
    v1::JobInfo info(const std::string& id) {
        v1::JobInfo j;
        EXPECT_TRUE(c_->getJob(id, &j).ok());
        return j;
    }

    std::filesystem::path dir_;
    double unitSeconds_ = CoordinatorOptions{}.unitSeconds;  // set before start()
    size_t maxEndedLeases_ = CoordinatorOptions{}.maxEndedLeases;
    RetentionPolicy retention_ = CoordinatorOptions{}.retention;
    std::unique_ptr<Coordinator> c_;
    Digest scene_;
};

}  // namespace tessera::coord::testing
