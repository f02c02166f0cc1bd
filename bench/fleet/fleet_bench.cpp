// The coordinator under a fleet: one real tessera-coordinator process and N simulated
// workers (threads of this process, over gRPC on loopback) that lease, "render" for about
// S seconds, heartbeat, and return a tile result of a real tile's size. Prints what it
// cost the coordinator (CPU over wall time, RSS) and the workers (lease and complete
// latencies), and whether every leased unit was merged or requeued. By default the workers
// start at random times within one unit's length, as in a farm that has run for a while;
// --start together has them all lease at once, as after a coordinator restart. The workers'
// own wake-up delays are reported too: on a small machine the simulated fleet's threads
// compete with the coordinator, and a late wake-up shows in the latencies measured here.
#include <fmt/format.h>
#include <grpcpp/grpcpp.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "bench_process.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/tiling.h"
#include "tessera/v1/client.grpc.pb.h"
#include "tessera/v1/worker.grpc.pb.h"
#include "tessera/weighted_tile.h"

namespace {

namespace fs = std::filesystem;
using namespace tessera;
using Clock = std::chrono::steady_clock;
using bench::percentile;
using bench::processCpuSeconds;
using bench::statusMiB;
using bench::tileFor;

struct Totals {
    std::mutex mu;
    std::vector<double> leaseMs, completeMs, wakeMs;
    uint64_t leased = 0, merged = 0, requeued = 0, rpcErrors = 0, heartbeats = 0, revoked = 0;
    uint64_t tileBytes = 0;
};

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"The coordinator with a fleet of simulated workers over loopback gRPC"};
    int workers = 100, connections = 0, tile = 32, width = 512, height = 512;
    double unitSeconds = 3, seconds = 30;
    bool json = false;
    std::string coordinatorPath, state, start = "spread";
    app.add_option("--workers", workers, "Simulated workers")->check(CLI::Range(1, 100000));
    app.add_option("--unit-seconds", unitSeconds, "How long each simulated unit renders")
        ->check(CLI::Range(0.0, 3600.0));
    app.add_option("--seconds", seconds, "How long workers keep leasing")
        ->check(CLI::Range(0.1, 86400.0));
    app.add_option("--connections", connections,
                   "gRPC connections the workers share (0: one per worker up to 256)");
    app.add_option("--tile", tile, "Tile size of the job")->check(CLI::Range(8, 256));
    app.add_option("--coordinator", coordinatorPath,
                   "tessera-coordinator to run (default: the one beside this program)");
    app.add_option("--state", state,
                   "State folder of the coordinator (default: a new temporary one)");
    app.add_option("--start", start,
                   "spread: each worker's first lease at a random time within one unit's "
                   "length; together: all at once")
        ->check(CLI::IsMember({"spread", "together"}));
    app.add_flag("--json", json, "Print the figures as one JSON object");
    CLI11_PARSE(app, argc, argv);
    if (connections <= 0) connections = std::min(workers, 256);
    connections = std::min(connections, workers);

    const fs::path self = fs::read_symlink("/proc/self/exe");
    if (coordinatorPath.empty())
        coordinatorPath = (self.parent_path() / "tessera-coordinator").string();
    const bool ownState = state.empty();
    if (ownState)
        state = (fs::temp_directory_path() / fmt::format("tessera-fleet-{}", getpid())).string();
    fs::remove_all(state);
    fs::create_directories(state);
    // The coordinator as it runs in production, so that its CPU and memory are its own.
    std::string error;
    bench::CoordinatorProcess coordinator(coordinatorPath,
                                          {"--state", (fs::path(state) / "s").string(),
                                           "--log-level", "warn", "--max-jobs-per-client", "1000"},
                                          state, &error);
    const pid_t pid = coordinator.pid();
    const int port = coordinator.port();
    auto stopCoordinator = [&] {
        coordinator.stop();
        if (ownState) fs::remove_all(state);
    };
    if (!port) {
        fmt::print(stderr, "{}\n", error);
        stopCoordinator();
        return 1;
    }
    const std::string address = fmt::format("127.0.0.1:{}", port);
    std::vector<std::shared_ptr<grpc::Channel>> channels;
    for (int i = 0; i < connections; ++i) {
        grpc::ChannelArguments ca;
        ca.SetMaxSendMessageSize(farm::kMaxMessageBytes);
        ca.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
        ca.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
        ca.SetInt("tessera.bench.connection", i);  // distinct arguments: no shared connection
        channels.push_back(
            grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), ca));
    }

    // One job with more units than the fleet can render in the time (pass_spp 1).
    auto client = v1::ClientService::NewStub(channels[0]);
    const std::string sceneText = "<scene/>";
    const Digest scene = digestOf(sceneText);
    {
        grpc::ClientContext ctx;
        v1::UploadBlobsReply rep;
        auto w = client->UploadBlobs(&ctx, &rep);
        v1::UploadBlobsRequest r;
        *r.mutable_digest() = farm::toProto(scene);
        r.set_data(sceneText);
        w->Write(r);
        w->WritesDone();
        if (grpc::Status st = w->Finish(); !st.ok()) {
            fmt::print(stderr, "upload: {}\n", st.error_message());
            stopCoordinator();
            return 1;
        }
    }
    const uint64_t tiles =
        uint64_t((width + tile - 1) / tile) * uint64_t((height + tile - 1) / tile);
    const double expected = double(workers) * (seconds / std::max(unitSeconds, 0.01) + 2);
    const uint64_t spp = std::max<uint64_t>(8, uint64_t(2 * expected / double(tiles)) + 1);
    std::string jobId;
    {
        v1::SubmitJobRequest r;
        v1::JobSpec* s = r.mutable_spec();
        s->mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s->mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene);
        s->set_width(width);
        s->set_height(height);
        s->set_spp(spp);
        s->set_pass_spp(1);
        s->set_tile_size(tile);
        s->set_name("fleet");
        grpc::ClientContext ctx;
        v1::SubmitJobReply rep;
        if (grpc::Status st = client->SubmitJob(&ctx, r, &rep); !st.ok()) {
            fmt::print(stderr, "submit: {}\n", st.error_message());
            stopCoordinator();
            return 1;
        }
        jobId = rep.job_id();
    }

    Totals tot;
    std::atomic<bool> stop{false}, go{false};
    std::atomic<int> registered{0};
    Clock::time_point goAt;  // written before `go`
    std::vector<std::thread> threads;
    threads.reserve(size_t(workers));
    for (int i = 0; i < workers; ++i)
        threads.emplace_back([&, i] {
            auto stub = v1::WorkerService::NewStub(channels[size_t(i % connections)]);
            std::string id;
            std::chrono::milliseconds hbEvery{5000};
            {
                v1::RegisterWorkerRequest r;
                r.set_name(fmt::format("sim-{}", i));
                r.set_threads(1);
                v1::RegisterWorkerReply rep;
                grpc::ClientContext ctx;
                if (!stub->RegisterWorker(&ctx, r, &rep).ok()) {
                    std::lock_guard<std::mutex> g(tot.mu);
                    ++tot.rpcErrors;
                    ++registered;
                    return;
                }
                id = rep.worker_id();
                hbEvery =
                    std::chrono::milliseconds(std::max<uint32_t>(10, rep.heartbeat_interval_ms()));
            }
            ++registered;
            // Unit times spread ±10% so that the fleet does not call in lockstep.
            std::mt19937 rng(uint32_t(i) * 7919u + 1);
            std::uniform_real_distribution<double> spread(0.9, 1.1);
            std::vector<double> leaseMs, completeMs, wakeMs;
            auto sleepUntil = [&](Clock::time_point t) {
                std::this_thread::sleep_until(t);
                wakeMs.push_back(
                    std::chrono::duration<double, std::milli>(Clock::now() - t).count());
            };
            while (!go) std::this_thread::sleep_for(std::chrono::milliseconds(5));
            if (start == "spread")
                sleepUntil(
                    goAt +
                    std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                        unitSeconds * std::uniform_real_distribution<double>(0.0, 1.0)(rng))));
            uint64_t leased = 0, merged = 0, requeued = 0, errors = 0, hbs = 0, revoked = 0,
                     bytes = 0;
            while (!stop) {
                v1::LeaseWorkRequest lr;
                lr.set_worker_id(id);
                lr.set_wait_ms(500);
                v1::LeaseWorkReply l;
                auto t0 = Clock::now();
                {
                    grpc::ClientContext ctx;
                    if (!stub->LeaseWork(&ctx, lr, &l).ok()) {
                        ++errors;
                        std::this_thread::sleep_for(std::chrono::milliseconds(100));
                        continue;
                    }
                }
                if (!l.has_work()) continue;  // a long poll that ended empty: not a latency
                leaseMs.push_back(
                    std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
                ++leased;
                const auto renderUntil =
                    Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(unitSeconds * spread(rng)));
                bool lost = false;
                for (auto next = Clock::now() + hbEvery; Clock::now() < renderUntil;) {
                    sleepUntil(std::min(next, renderUntil));
                    if (Clock::now() < next) continue;
                    next += hbEvery;
                    v1::HeartbeatRequest hr;
                    hr.set_worker_id(id);
                    hr.add_lease_ids(l.lease_id());
                    v1::HeartbeatReply hrep;
                    grpc::ClientContext ctx;
                    ++hbs;
                    if (stub->Heartbeat(&ctx, hr, &hrep).ok() &&
                        hrep.revoked_lease_ids_size() > 0) {
                        ++revoked;
                        lost = true;
                        break;
                    }
                }
                if (lost) {
                    ++requeued;  // the coordinator revoked it: the unit is pending again
                    continue;
                }
                v1::CompleteWorkRequest cr;
                cr.set_worker_id(id);
                cr.set_lease_id(l.lease_id());
                cr.set_tile_exr(tileFor(l.unit()));
                cr.set_render_seconds(unitSeconds);
                bytes += cr.tile_exr().size();
                v1::CompleteWorkReply rep;
                t0 = Clock::now();
                grpc::ClientContext ctx;
                grpc::Status st = stub->CompleteWork(&ctx, cr, &rep);
                completeMs.push_back(
                    std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
                if (!st.ok())
                    ++errors;
                else if (rep.merged())
                    ++merged;
                else
                    ++requeued;  // expired or revoked meanwhile: requeued by the coordinator
            }
            std::lock_guard<std::mutex> g(tot.mu);
            tot.leaseMs.insert(tot.leaseMs.end(), leaseMs.begin(), leaseMs.end());
            tot.completeMs.insert(tot.completeMs.end(), completeMs.begin(), completeMs.end());
            tot.wakeMs.insert(tot.wakeMs.end(), wakeMs.begin(), wakeMs.end());
            tot.leased += leased;
            tot.merged += merged;
            tot.requeued += requeued;
            tot.rpcErrors += errors;
            tot.heartbeats += hbs;
            tot.revoked += revoked;
            tot.tileBytes += bytes;
        });
    while (registered < workers) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    // The measurement starts once the fleet is registered and ends when the last unit is in.
    const double cpu0 = processCpuSeconds(pid);
    const auto wall0 = Clock::now();
    goAt = wall0;
    go = true;
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    stop = true;  // each worker completes the unit it holds, then stops
    for (auto& t : threads) t.join();
    const double wall = std::chrono::duration<double>(Clock::now() - wall0).count();
    const double cpu = processCpuSeconds(pid) - cpu0;
    const double rss = statusMiB(pid, "VmRSS"), hwm = statusMiB(pid, "VmHWM");

    v1::JobInfo info;
    {
        v1::GetJobRequest r;
        r.set_job_id(jobId);
        v1::GetJobReply rep;
        grpc::ClientContext ctx;
        if (client->GetJob(&ctx, r, &rep).ok()) info = rep.job();
    }
    stopCoordinator();

    // Lost: leased, and neither merged nor known to be back in the queue. The coordinator's
    // own count of merged units must agree, and it must hold no lease any more.
    const int64_t lost = int64_t(tot.leased) - int64_t(tot.merged) - int64_t(tot.requeued);
    const bool agrees = info.units_done() == tot.merged && info.units_leased() == 0;
    nlohmann::json out = {
        {"workers", workers},
        {"connections", connections},
        {"unit_seconds", unitSeconds},
        {"seconds", wall},
        {"coordinator_cpu_seconds", cpu},
        {"coordinator_cpu_cores", wall > 0 ? cpu / wall : 0.0},
        {"coordinator_rss_mib", rss},
        {"coordinator_peak_rss_mib", hwm},
        {"lease_p50_ms", percentile(tot.leaseMs, 0.50)},
        {"lease_p99_ms", percentile(tot.leaseMs, 0.99)},
        {"complete_p50_ms", percentile(tot.completeMs, 0.50)},
        {"complete_p99_ms", percentile(tot.completeMs, 0.99)},
        {"start", start},
        {"client_wake_p50_ms", percentile(tot.wakeMs, 0.50)},
        {"client_wake_p99_ms", percentile(tot.wakeMs, 0.99)},
        {"units_leased", tot.leased},
        {"units_done", tot.merged},
        {"units_requeued", tot.requeued},
        {"units_lost", lost},
        {"coordinator_units_done", info.units_done()},
        {"coordinator_units_leased", info.units_leased()},
        {"coordinator_agrees", agrees},
        {"rpc_errors", tot.rpcErrors},
        {"heartbeats", tot.heartbeats},
        {"mean_tile_bytes",
         tot.completeMs.empty() ? 0.0 : double(tot.tileBytes) / double(tot.completeMs.size())},
    };
    if (json) {
        fmt::print("{}\n", out.dump());
    } else {
        fmt::print(
            "{} workers, {:.2f} s units, {:.1f} s: coordinator {:.3f} cores, RSS {:.1f} MiB; "
            "lease p99 {:.1f} ms, complete p99 {:.1f} ms; {} units done, {} requeued, {} lost{}\n",
            workers, unitSeconds, wall, cpu / wall, rss, percentile(tot.leaseMs, 0.99),
            percentile(tot.completeMs, 0.99), tot.merged, tot.requeued, lost,
            agrees ? "" : " (the coordinator's counts disagree)");
    }
    return lost == 0 && agrees ? 0 : 3;
}
