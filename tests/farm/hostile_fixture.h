// A coordinator served on 127.0.0.1 (port 0) and driven only through raw gRPC stubs, as a
// broken or hostile peer would: the fixture of the tests that probe the farm's defences.
#pragma once

#include <fmt/format.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "coordinator.h"
#include "services.h"
#include "sqlite_store.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/v1/client.grpc.pb.h"
#include "tessera/v1/worker.grpc.pb.h"
#include "tessera/weighted_tile.h"

namespace tessera::coord::testing {

class HostileTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = std::filesystem::path("hostile-test") /
               ::testing::UnitTest::GetInstance()->current_test_info()->name();
        std::filesystem::remove_all(dir_);
        std::filesystem::create_directories(dir_);
        opts_.stateDir = dir_;
        opts_.leaseTtl = std::chrono::seconds(30);
        opts_.checkpointEvery = std::chrono::hours(1);
        opts_.unitSeconds = 0;
    }
    void TearDown() override { stop(); }

    // Starts (or restarts, on the same state folder) the coordinator and its gRPC port.
    void start() {
        stop();
        coord_ = std::make_unique<Coordinator>(
            opts_, std::make_unique<SqliteStateStore>(dir_ / "tessera.db"));
        server_ = startServer(*coord_, "127.0.0.1:0");
        auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port),
                                      grpc::InsecureChannelCredentials());
        client_ = v1::ClientService::NewStub(ch);
        worker_ = v1::WorkerService::NewStub(ch);
        scene_ = upload(sceneWith(1));
    }
    // A coordinator destroyed without flush, as by kill -9 (the checkpoints written so far stay).
    void stop() {
        if (server_) server_->server->Shutdown(std::chrono::system_clock::now());
        if (coord_) coord_->shutdown();
        server_.reset();
        coord_.reset();
    }

    // Whether `f` holds within `limit` (polled): a bound on waiting, never a timing assertion.
    template <class F>
    static bool eventually(F f, std::chrono::milliseconds limit = std::chrono::seconds(20)) {
        const auto end = std::chrono::steady_clock::now() + limit;
        while (std::chrono::steady_clock::now() < end) {
            if (f()) return true;
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        return f();
    }

    static std::unique_ptr<grpc::ClientContext> ctx() {
        auto c = std::make_unique<grpc::ClientContext>();
        c->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
        return c;
    }

    Digest upload(const std::string& bytes) {
        Digest d = digestOf(bytes);
        v1::UploadBlobsReply rep;
        auto c = ctx();
        auto w = client_->UploadBlobs(c.get(), &rep);
        v1::UploadBlobsRequest m;
        *m.mutable_digest() = farm::toProto(d);
        m.set_data(bytes);
        w->Write(m);
        w->WritesDone();
        EXPECT_TRUE(w->Finish().ok());
        return d;
    }

    // A scene file whose camera's filter reaches `border` pixels beyond a tile: a box (weights
    // in [0, 1]), or with `negativeLobes` a Mitchell filter (negative weights too). The
    // coordinator takes a job's filter facts from its scene file.
    static std::string sceneWith(int border, bool negativeLobes = false) {
        return fmt::format(
            "<scene>\n  <camera type=\"perspective\">\n    <rfilter type=\"{}\">\n      "
            "<float name=\"radius\" value=\"{}\"/>\n    </rfilter>\n  </camera>\n</scene>\n",
            negativeLobes ? "mitchell" : "box", border + 0.5);
    }

    // A 64x32 job in 32-pixel tiles (2 tiles), `spp` passes of 1 sample, of the fixture's scene
    // (a box filter of border 1); with `border` >= 0 also the client's filter facts: that border
    // and box weights in [0, 1] (the coordinator goes by the scene's all the same).
    v1::JobSpec spec(uint64_t spp = 4, int border = 1) const {
        v1::JobSpec s;
        s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene_);
        s.set_width(64);
        s.set_height(32);
        s.set_spp(spp);
        s.set_pass_spp(1);
        s.set_tile_size(32);
        s.set_integrator_name("test");
        if (border >= 0) {
            s.mutable_filter()->set_border(border);
            s.mutable_filter()->set_weight_min(0);
            s.mutable_filter()->set_weight_max(1);
        }
        return s;
    }
    grpc::Status submit(const v1::JobSpec& s, std::string* id) {
        v1::SubmitJobRequest r;
        *r.mutable_spec() = s;
        v1::SubmitJobReply rep;
        auto c = ctx();
        grpc::Status st = client_->SubmitJob(c.get(), r, &rep);
        if (id) *id = rep.job_id();
        return st;
    }
    std::string submitOk(const v1::JobSpec& s) {
        std::string id;
        grpc::Status st = submit(s, &id);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return id;
    }
    std::string registerWorker(const std::string& name, uint32_t threads = 0) {
        v1::RegisterWorkerRequest r;
        r.set_name(name);
        r.set_threads(threads);
        v1::RegisterWorkerReply rep;
        auto c = ctx();
        EXPECT_TRUE(worker_->RegisterWorker(c.get(), r, &rep).ok());
        return rep.worker_id();
    }
    bool lease(const std::string& w, v1::LeaseWorkReply* out, uint32_t waitMs = 0) {
        v1::LeaseWorkRequest r;
        r.set_worker_id(w);
        r.set_wait_ms(waitMs);
        *out = v1::LeaseWorkReply();
        auto c = ctx();
        grpc::Status st = worker_->LeaseWork(c.get(), r, out);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return out->has_work();
    }
    // What an honest worker returns for the unit: value `v` per sample, region grown by
    // `border`; `edit` may then spoil it.
    static WeightedTile tileFor(const v1::WorkUnit& u, float v, int border,
                                const std::function<void(WeightedTile&)>& edit = {}) {
        WeightedTile t;
        t.allocate(farm::fromProto(u.tile()), border, u.width(), u.height());
        t.sampleBegin = u.sample_begin();
        t.sampleEnd = u.sample_end();
        const float n = float(u.sample_end() - u.sample_begin());
        for (int y = t.tile.y0; y < t.tile.y1; ++y)
            for (int x = t.tile.x0; x < t.tile.x1; ++x) {
                size_t i = t.index(x, y);
                for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = v * n;
                t.rgbw[i * 4 + 3] = n;
                t.count[i] = uint32_t(n);
            }
        if (edit) edit(t);
        return t;
    }
    // A worker's result of the leased unit: tile `t`.
    static v1::CompleteWorkRequest resultOf(const std::string& w, const v1::LeaseWorkReply& l,
                                            const WeightedTile& t) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(encodeTileExr(t));
        return r;
    }
    // The leased unit failed on the worker, saying `message`.
    grpc::Status failLease(const std::string& w, const v1::LeaseWorkReply& l,
                           const std::string& message) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_error(message);
        v1::CompleteWorkReply rep;
        return completeRaw(r, &rep);
    }
    grpc::Status completeRaw(const v1::CompleteWorkRequest& r, v1::CompleteWorkReply* rep) {
        auto c = ctx();
        return worker_->CompleteWork(c.get(), r, rep);
    }
    v1::CompleteWorkReply complete(const std::string& w, const v1::LeaseWorkReply& l,
                                   const WeightedTile& t) {
        v1::CompleteWorkRequest r;
        r.set_worker_id(w);
        r.set_lease_id(l.lease_id());
        r.set_tile_exr(encodeTileExr(t));
        v1::CompleteWorkReply rep;
        grpc::Status st = completeRaw(r, &rep);
        EXPECT_TRUE(st.ok()) << st.error_message();
        return rep;
    }
    v1::JobInfo job(const std::string& id) {
        v1::GetJobRequest r;
        r.set_job_id(id);
        v1::GetJobReply rep;
        auto c = ctx();
        EXPECT_TRUE(client_->GetJob(c.get(), r, &rep).ok());
        return rep.job();
    }
    // Leases and completes honestly (value `v`, `border`) until no unit is left.
    void renderAll(const std::string& w, float v = 0.5f, int border = 1) {
        v1::LeaseWorkReply l;
        while (lease(w, &l)) ASSERT_TRUE(complete(w, l, tileFor(l.unit(), v, border)).merged());
    }

    std::filesystem::path dir_;
    CoordinatorOptions opts_;
    std::unique_ptr<Coordinator> coord_;
    std::unique_ptr<CoordinatorServer> server_;
    std::unique_ptr<v1::ClientService::Stub> client_;
    std::unique_ptr<v1::WorkerService::Stub> worker_;
    Digest scene_;
};

}  // namespace tessera::coord::testing
