// The simulated workers of tessera-bench-fleet: each leases, "renders" for about S seconds,
// returns a tile result and takes its next unit, over gRPC's callback API. They call as
// tessera-worker does: a result asks for the next unit and carries the heartbeat (when the
// coordinator takes heartbeats with results), and a heartbeat call goes out only when no
// result carried one for an interval. `leaseCalls` makes the older shape instead: a LeaseWork
// call per unit, and heartbeats only during units longer than the interval. A few timer threads and
// gRPC's own few threads drive the whole fleet: with a thread per simulated worker, a thousand
// threads waking together would take the cores from the coordinator on a small machine, and their
// own late wake-ups would count as latency.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <queue>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "bench_process.h"
#include "tessera/build_info.h"
#include "tessera/v1/worker.grpc.pb.h"

namespace tessera::bench {

class SimFleet {
public:
    using Clock = std::chrono::steady_clock;
    struct Totals {
        std::vector<double> leaseMs, completeMs, wakeMs;
        uint64_t leased = 0, merged = 0, requeued = 0, rpcErrors = 0, heartbeats = 0;
        uint64_t calls = 0;  // LeaseWork, Heartbeat and CompleteWork calls
        uint64_t tileBytes = 0;
        std::string firstError;  // of the first call that failed, to tell what failed
    };

    // `stubs`: the connections the workers share (worker i uses stubs[i % size]).
    SimFleet(std::vector<std::unique_ptr<v1::WorkerService::Stub>> stubs, int workers,
             double unitSeconds, bool leaseCalls = false)
        : stubs_(std::move(stubs)),
          unitSeconds_(unitSeconds),
          leaseCalls_(leaseCalls),
          sims_(size_t(workers)) {
        for (size_t i = 0; i < sims_.size(); ++i) {
            sims_[i].index = i;
            sims_[i].rng.seed(uint32_t(i) * 7919u + 1);
        }
    }
    ~SimFleet() {
        {
            std::lock_guard<std::mutex> g(mu_);
            quit_ = true;
        }
        cv_.notify_all();
        for (auto& t : timers_) t.join();
    }

    // Registers every worker (a few at a time); returns how many registered.
    int registerAll() {
        std::atomic<size_t> next{0};
        std::atomic<int> ok{0};
        std::vector<std::thread> ths;
        for (int t = 0; t < 8; ++t)
            ths.emplace_back([&] {
                for (size_t i; (i = next++) < sims_.size();) {
                    Sim& s = sims_[i];
                    v1::RegisterWorkerRequest r;
                    r.set_name("sim-" + std::to_string(i));
                    r.set_threads(1);
                    r.set_version(fullVersion());  // a fleet of this build: no mismatch
                    v1::RegisterWorkerReply rep;
                    grpc::ClientContext ctx;
                    grpc::Status st = stub(s).RegisterWorker(&ctx, r, &rep);
                    if (!st.ok()) {
                        error("RegisterWorker", st);
                        continue;
                    }
                    s.id = rep.worker_id();
                    s.hbEvery = std::chrono::milliseconds(
                        std::max<uint32_t>(10, rep.heartbeat_interval_ms()));
                    s.beatInResults = rep.heartbeat_in_results() && !leaseCalls_;
                    ++ok;
                }
            });
        for (auto& t : ths) t.join();
        return ok;
    }

    // Starts the fleet: each registered worker's first lease at `start` plus a random share
    // of one unit's length (`spread`), or at `start` itself.
    void run(Clock::time_point start, bool spread) {
        {
            std::lock_guard<std::mutex> g(mu_);
            for (const Sim& s : sims_) active_ += s.id.empty() ? 0 : 1;
        }
        // Several, so that encoding a wave of results does not hold up the calls due.
        for (int t = 0; t < 4; ++t) timers_.emplace_back([this] { timerLoop(); });
        for (Sim& s : sims_) {
            if (s.id.empty()) continue;
            const double offset =
                spread ? unitSeconds_ * std::uniform_real_distribution<double>(0, 1)(s.rng) : 0;
            s.nextHb = start + seconds(offset) + s.hbEvery;
            at(start + seconds(offset), [this, &s] { lease(s); });
        }
    }
    // Each worker completes the unit it holds and stops; returns once all have.
    Totals stop() {
        stopping_ = true;
        {
            std::unique_lock<std::mutex> lk(mu_);
            doneCv_.wait(lk, [&] { return active_ == 0; });
        }
        Totals t;
        for (Sim& s : sims_) {
            t.leaseMs.insert(t.leaseMs.end(), s.leaseMs.begin(), s.leaseMs.end());
            t.completeMs.insert(t.completeMs.end(), s.completeMs.begin(), s.completeMs.end());
            t.leased += s.leased;
            t.merged += s.merged;
            t.requeued += s.requeued;
            t.rpcErrors += s.errors;
            t.heartbeats += s.heartbeats;
            t.calls += s.calls;
            t.tileBytes += s.tileBytes;
        }
        std::lock_guard<std::mutex> g(mu_);
        t.wakeMs = wakeMs_;
        t.rpcErrors += registerErrors_;
        t.firstError = firstError_;
        return t;
    }

private:
    struct Sim {
        size_t index = 0;
        std::string id;
        std::chrono::milliseconds hbEvery{5000};
        bool beatInResults = false;
        std::mt19937 rng;
        // The call in flight (one at a time); the previous context is kept until the next
        // call, so that none is destroyed inside its own callback.
        std::unique_ptr<grpc::ClientContext> ctx, oldCtx;
        v1::LeaseWorkRequest leaseReq;
        v1::LeaseWorkReply leaseRep;
        v1::HeartbeatRequest hbReq;
        v1::HeartbeatReply hbRep;
        v1::CompleteWorkRequest completeReq;
        v1::CompleteWorkReply completeRep;
        Clock::time_point t0, renderUntil, nextHb;
        std::atomic<bool> encoded{false};  // completeReq holds this unit's result
        std::vector<double> leaseMs, completeMs;
        uint64_t leased = 0, merged = 0, requeued = 0, errors = 0, heartbeats = 0, tileBytes = 0;
        uint64_t calls = 0;
    };
    struct Event {
        Clock::time_point when;
        uint64_t seq;
        std::function<void()> fn;
        bool timed;  // a call that is due then: its lateness is reported
        bool operator>(const Event& o) const {
            return when != o.when ? when > o.when : seq > o.seq;
        }
    };

    static Clock::duration seconds(double s) {
        return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
    }
    static double msSince(Clock::time_point t) {
        return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
    }
    v1::WorkerService::Stub& stub(const Sim& s) { return *stubs_[s.index % stubs_.size()]; }
    grpc::ClientContext* newContext(Sim& s) {
        s.oldCtx = std::move(s.ctx);
        s.ctx = std::make_unique<grpc::ClientContext>();
        return s.ctx.get();
    }
    void error(const char* rpc, const grpc::Status& st) {
        std::lock_guard<std::mutex> g(mu_);
        ++registerErrors_;
        if (firstError_.empty())
            firstError_ = std::string(rpc) + ": code " + std::to_string(int(st.error_code())) +
                          ": " + st.error_message();
    }
    void callError(Sim& s, const char* rpc, const grpc::Status& st) {
        ++s.errors;
        std::lock_guard<std::mutex> g(mu_);
        if (firstError_.empty())
            firstError_ = std::string(rpc) + ": code " + std::to_string(int(st.error_code())) +
                          ": " + st.error_message();
    }
    void at(Clock::time_point when, std::function<void()> fn, bool timed = true) {
        {
            std::lock_guard<std::mutex> g(mu_);
            events_.push({when, seq_++, std::move(fn), timed});
        }
        cv_.notify_one();
    }
    void finished() {
        std::lock_guard<std::mutex> g(mu_);
        if (--active_ == 0) doneCv_.notify_all();
    }
    void timerLoop() {
        std::unique_lock<std::mutex> lk(mu_);
        while (!quit_) {
            if (events_.empty()) {
                cv_.wait(lk);
                continue;
            }
            const Clock::time_point when = events_.top().when;
            if (Clock::now() < when) {
                cv_.wait_until(lk, when);
                continue;
            }
            auto fn = std::move(const_cast<Event&>(events_.top()).fn);
            const bool timed = events_.top().timed;
            events_.pop();
            // How late the fleet calls: what it adds to the latencies it measures.
            if (timed) wakeMs_.push_back(msSince(when));
            lk.unlock();
            fn();
            lk.lock();
        }
    }

    void lease(Sim& s) {
        if (stopping_) return finished();
        s.leaseReq.set_worker_id(s.id);
        s.leaseReq.set_wait_ms(500);
        s.leaseRep.Clear();
        s.t0 = Clock::now();
        ++s.calls;
        stub(s).async()->LeaseWork(newContext(s), &s.leaseReq, &s.leaseRep,
                                   [this, &s](grpc::Status st) { leased(s, st); });
    }
    void leased(Sim& s, const grpc::Status& st) {
        if (!st.ok()) {
            callError(s, "LeaseWork", st);
            return at(Clock::now() + std::chrono::milliseconds(100), [this, &s] { lease(s); });
        }
        if (!s.leaseRep.has_work()) return lease(s);  // a long poll that ended empty
        s.leaseMs.push_back(msSince(s.t0));
        begin(s);
    }
    // The unit in s.leaseRep starts rendering.
    void begin(Sim& s) {
        ++s.leased;
        // Unit times spread ±10% so that the fleet does not call in lockstep.
        const auto now = Clock::now();
        s.renderUntil =
            now + seconds(unitSeconds_ * std::uniform_real_distribution<double>(0.9, 1.1)(s.rng));
        if (leaseCalls_) s.nextHb = now + s.hbEvery;
        // The result is encoded while the unit "renders" (on the timer thread, not gRPC's):
        // a thousand results due at once are then sent at once.
        s.encoded = false;
        at(
            now, [this, &s] { encode(s); }, /*timed=*/false);
        at(std::min(s.nextHb, s.renderUntil), [this, &s] { tick(s); });
    }
    void encode(Sim& s) {
        s.encoded = false;
        s.completeReq.Clear();
        s.completeReq.set_worker_id(s.id);
        s.completeReq.set_lease_id(s.leaseRep.lease_id());
        s.completeReq.set_tile_exr(tileFor(s.leaseRep.unit()));
        s.completeReq.set_render_seconds(unitSeconds_);
        s.encoded = true;
    }
    void tick(Sim& s) {
        if (Clock::now() >= s.renderUntil) return complete(s);
        s.nextHb = Clock::now() + s.hbEvery;
        s.hbReq.set_worker_id(s.id);
        s.hbReq.clear_lease_ids();
        s.hbReq.add_lease_ids(s.leaseRep.lease_id());
        s.hbRep.Clear();
        ++s.heartbeats;
        ++s.calls;
        stub(s).async()->Heartbeat(newContext(s), &s.hbReq, &s.hbRep, [this, &s](grpc::Status st) {
            if (st.ok() && s.hbRep.revoked_lease_ids_size() > 0) {
                ++s.requeued;  // the coordinator revoked it: the unit is pending again
                return lease(s);
            }
            at(std::min(s.nextHb, s.renderUntil), [this, &s] { tick(s); });
        });
    }
    void complete(Sim& s) {
        if (!s.encoded) {  // the fleet is behind with its encoding: the unit "renders" on
            at(
                Clock::now() + std::chrono::milliseconds(1), [this, &s] { complete(s); }, false);
            return;
        }
        s.encoded = false;
        s.tileBytes += s.completeReq.tile_exr().size();
        if (!leaseCalls_) s.completeReq.set_want_units(stopping_ ? 0 : 1);
        if (s.beatInResults) s.completeReq.mutable_heartbeat()->set_load(1.0);
        s.completeRep.Clear();
        s.t0 = Clock::now();
        ++s.calls;
        stub(s).async()->CompleteWork(newContext(s), &s.completeReq, &s.completeRep,
                                      [this, &s](grpc::Status st) { completed(s, st); });
    }
    void completed(Sim& s, const grpc::Status& st) {
        s.completeMs.push_back(msSince(s.t0));
        if (!st.ok())
            callError(s, "CompleteWork", st);
        else if (s.completeRep.merged())
            ++s.merged;
        else
            ++s.requeued;  // expired or revoked meanwhile
        if (st.ok() && s.completeRep.has_heartbeat()) s.nextHb = s.t0 + s.hbEvery;
        // A unit that came with the reply is rendered, even by a fleet that is stopping.
        if (st.ok() && s.completeRep.next().has_work()) {
            s.leaseRep = std::move(*s.completeRep.mutable_next());
            return begin(s);
        }
        lease(s);
    }

    std::vector<std::unique_ptr<v1::WorkerService::Stub>> stubs_;
    double unitSeconds_;
    bool leaseCalls_;
    std::vector<Sim> sims_;
    std::atomic<bool> stopping_{false};
    std::mutex mu_;  // the timer's queue, the counters below
    std::condition_variable cv_, doneCv_;
    std::priority_queue<Event, std::vector<Event>, std::greater<>> events_;
    uint64_t seq_ = 0;
    bool quit_ = false;
    int active_ = 0;
    std::vector<double> wakeMs_;
    uint64_t registerErrors_ = 0;
    std::string firstError_;
    std::vector<std::thread> timers_;
};

}  // namespace tessera::bench
