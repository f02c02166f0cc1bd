// What `tessera workers` shows of a worker and its machine (host facts, tags, late and
// offline, one row per name) and how tags steer a job's units, through raw gRPC.
#include <gtest/gtest.h>

#include <thread>

#include "hostile_fixture.h"
#include "scheduling.h"
#include "tessera/farm/json.h"
#include "worker_registry.h"

namespace tessera::coord::testing {
namespace {

using namespace std::chrono_literals;

class WorkerHosts : public HostileTest {
protected:
    std::string registerWith(const std::string& name, std::vector<std::string> tags,
                             grpc::Status* status = nullptr) {
        v1::RegisterWorkerRequest r;
        r.set_name(name);
        r.set_threads(2);
        r.set_version("0.1.0 (commit test)");
        r.set_host_name("render-07");
        r.set_cpu_model("Some CPU @ 3.0GHz");
        r.set_cores(16);
        r.set_isa("avx2");
        r.set_load(0.5);
        for (auto& t : tags) r.add_tags(t);
        v1::RegisterWorkerReply rep;
        auto c = ctx();
        grpc::Status st = worker_->RegisterWorker(c.get(), r, &rep);
        if (status)
            *status = st;
        else
            EXPECT_TRUE(st.ok()) << st.error_message();
        return rep.worker_id();
    }
    std::vector<v1::WorkerInfo> workers() {
        v1::ListWorkersReply rep;
        auto c = ctx();
        EXPECT_TRUE(client_->ListWorkers(c.get(), {}, &rep).ok());
        return {rep.workers().begin(), rep.workers().end()};
    }
    v1::WorkerInfo workerInfo(const std::string& id) {
        for (auto& w : workers())
            if (w.worker_id() == id) return w;
        ADD_FAILURE() << "no worker " << id;
        return {};
    }
    bool heartbeat(const std::string& id, double load) {
        v1::HeartbeatRequest r;
        r.set_worker_id(id);
        r.set_load(load);
        v1::HeartbeatReply rep;
        auto c = ctx();
        return worker_->Heartbeat(c.get(), r, &rep).ok();
    }
};

TEST_F(WorkerHosts, HostFactsAndTagsAreListedAndTheLoadFollowsHeartbeats) {
    start();
    const std::string w = registerWith("w1", {"gpu", "big-mem"});
    v1::WorkerInfo i = workerInfo(w);
    EXPECT_EQ(i.host_name(), "render-07");
    EXPECT_EQ(i.cpu_model(), "Some CPU @ 3.0GHz");
    EXPECT_EQ(i.cores(), 16);
    EXPECT_EQ(i.isa(), "avx2");
    EXPECT_DOUBLE_EQ(i.load(), 0.5);
    EXPECT_EQ(i.version(), "0.1.0 (commit test)");
    ASSERT_EQ(i.tags_size(), 2);
    EXPECT_EQ(i.tags(0), "gpu");
    ASSERT_TRUE(heartbeat(w, 3.25));
    EXPECT_DOUBLE_EQ(workerInfo(w).load(), 3.25);
    const nlohmann::json j = farm::workerJson(workerInfo(w), farm::nowUnix());
    EXPECT_EQ(j["host"], "render-07");
    EXPECT_EQ(j["cores"], 16);
    EXPECT_EQ(j["isa"], "avx2");
    EXPECT_EQ(j["tags"], nlohmann::json({"gpu", "big-mem"}));
    EXPECT_DOUBLE_EQ(j["load"].get<double>(), 3.25);
}

TEST_F(WorkerHosts, BadWorkerTagsAreRefused) {
    start();
    grpc::Status st;
    registerWith("w1", {"has space"}, &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    registerWith("w1", {std::string(kMaxTagBytes + 1, 'a')}, &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    registerWith("w1", std::vector<std::string>(kMaxTags + 1, "a"), &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    registerWith("w1", {""}, &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(WorkerHosts, RequiredTagsAreBounded) {
    start();
    std::string id;
    for (auto tags : {std::vector<std::string>{"a b"}, std::vector<std::string>{"a\n"},
                      std::vector<std::string>(kMaxTags + 1, "x"),
                      std::vector<std::string>{std::string(kMaxTagBytes + 1, 'x')}}) {
        v1::JobSpec s = spec();
        for (auto& t : tags) s.add_require_tags(t);
        EXPECT_EQ(submit(s, &id).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    }
}

TEST_F(WorkerHosts, AJobGoesOnlyToWorkersWithEveryTagItRequiresAndSaysWhyItWaits) {
    start();
    const std::string plain = registerWith("plain", {});
    const std::string half = registerWith("half", {"gpu"});
    v1::JobSpec s = spec();
    s.add_require_tags("gpu");
    s.add_require_tags("big-mem");
    const std::string id = submitOk(s);
    v1::LeaseWorkReply l;
    EXPECT_FALSE(lease(plain, &l));
    EXPECT_FALSE(lease(half, &l));
    v1::JobInfo j = job(id);
    EXPECT_EQ(j.state(), v1::JOB_STATE_QUEUED);
    EXPECT_NE(j.waiting_reason().find("gpu,big-mem"), std::string::npos) << j.waiting_reason();
    ASSERT_EQ(j.require_tags_size(), 2);
    EXPECT_EQ(farm::jobJson(j)["waiting_reason"], j.waiting_reason());
    // A job that asks nothing is taken by anyone meanwhile.
    const std::string free = submitOk(spec());
    ASSERT_TRUE(lease(plain, &l));
    EXPECT_EQ(l.unit().job_id(), free);

    const std::string both = registerWith("both", {"big-mem", "gpu", "ssd"});
    EXPECT_EQ(job(id).waiting_reason(), "");
    ASSERT_TRUE(lease(both, &l));
    EXPECT_EQ(l.unit().job_id(), id);
}

TEST_F(WorkerHosts, ARetryOfATaggedJobIsNotLeftToAWorkerWithoutTheTag) {
    opts_.maxAttempts = 5;
    opts_.blocklistAfter = 5;
    start();
    const std::string plain = registerWith("plain", {});
    const std::string gpu = registerWith("gpu", {"gpu"});
    v1::JobSpec s = spec(1);
    s.add_require_tags("gpu");
    const std::string id = submitOk(s);
    v1::LeaseWorkReply l;
    ASSERT_TRUE(lease(gpu, &l));
    v1::CompleteWorkRequest fail;
    fail.set_worker_id(gpu);
    fail.set_lease_id(l.lease_id());
    fail.set_error("pretend it failed");
    v1::CompleteWorkReply rep;
    ASSERT_TRUE(completeRaw(fail, &rep).ok());
    // Only this worker may take the unit: it gets it again, although it failed it.
    renderAll(gpu);
    EXPECT_EQ(job(id).state(), v1::JOB_STATE_DONE);
    EXPECT_FALSE(lease(plain, &l));
}

TEST_F(WorkerHosts, ADeadWorkerIsLateOnceItsLeaseTtlPassed) {
    opts_.leaseTtl = 200ms;
    start();
    const std::string w = registerWith("w1", {});
    const auto until = std::chrono::steady_clock::now() + 20s;
    std::string state;
    while (std::chrono::steady_clock::now() < until &&
           (state = farm::workerStateName(workerInfo(w))) != "late")
        std::this_thread::sleep_for(50ms);
    EXPECT_EQ(state, "late");
    EXPECT_TRUE(workerInfo(w).online());
    // Heard from again: no longer late.
    ASSERT_TRUE(heartbeat(w, 1.0));
    EXPECT_NE(farm::workerStateName(workerInfo(w)), "late");
}

TEST_F(WorkerHosts, AWorkerInALongPollIsNotLate) {
    opts_.leaseTtl = 200ms;
    start();
    const std::string w = registerWith("w1", {});
    std::thread poll([&] {
        v1::LeaseWorkReply l;
        lease(w, &l, 2000);
    });
    std::this_thread::sleep_for(1000ms);  // well past the TTL, well within the poll
    EXPECT_EQ(farm::workerStateName(workerInfo(w)), "idle");
    poll.join();
}

TEST_F(WorkerHosts, ARestartedWorkerIsOneRow) {
    start();
    const std::string first = registerWith("w2", {});
    v1::DeregisterWorkerRequest d;
    d.set_worker_id(first);
    v1::DeregisterWorkerReply dr;
    auto c = ctx();
    ASSERT_TRUE(worker_->DeregisterWorker(c.get(), d, &dr).ok());
    const std::string second = registerWith("w2", {});
    std::vector<std::string> rows;
    for (auto& w : workers())
        if (w.name() == "w2") rows.push_back(w.worker_id());
    EXPECT_EQ(rows, std::vector<std::string>{second});
}

}  // namespace
}  // namespace tessera::coord::testing

namespace tessera::coord {
namespace {

using namespace std::chrono_literals;

TEST(WorkerRegistryLiveness, LateAfterTheTtlThenOfflineAndReplacedByItsSuccessor) {
    WorkerRegistry reg(10s);
    const auto t0 = WorkerRegistry::Clock::now();
    WorkerRecord r;
    r.id = "w-1";
    r.name = "a";
    reg.add(r, t0);
    const Worker& w = *reg.find("w-1");
    EXPECT_FALSE(reg.late(w, 1s, t0 + 999ms));
    EXPECT_TRUE(reg.late(w, 1s, t0 + 1s));
    EXPECT_FALSE(reg.late(w, 1s, t0 + 10s));  // offline by then, not late
    EXPECT_FALSE(reg.online(w, t0 + 10s));
    // Restarted under its name before the old record went offline: both are kept (the old
    // one is not listed once offline), and a later registration drops the offline one.
    r.id = "w-2";
    reg.add(r, t0 + 5s);
    EXPECT_TRUE(reg.has("w-1"));
    EXPECT_TRUE(reg.superseded("w-1", *reg.find("w-1")));
    EXPECT_FALSE(reg.superseded("w-2", *reg.find("w-2")));
    r.id = "w-3";
    reg.add(r, t0 + 12s);
    EXPECT_FALSE(reg.has("w-1"));
    EXPECT_TRUE(reg.has("w-2"));
}

}  // namespace
}  // namespace tessera::coord
