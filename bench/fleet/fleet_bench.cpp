// The coordinator under a fleet: one real tessera-coordinator process and N simulated
// workers (sim_fleet.h: driven by a few threads of this process, over gRPC on loopback) that
// lease, "render" for about S seconds, heartbeat, and return a tile result of a real tile's
// size. Prints what it cost the coordinator (CPU over wall time, RSS) and the workers (lease
// and complete latencies), and whether every leased unit was merged or requeued. By default
// the workers start at random times within one unit's length, as in a farm that has run for
// a while; --start together has them all lease at once, as after a coordinator restart. How
// late the fleet's timers fire is reported too: it adds to the latencies measured here.
#include <fmt/format.h>
#include <grpcpp/grpcpp.h>
#include <sched.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include "bench_process.h"
#include "sim_fleet.h"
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

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"The coordinator with a fleet of simulated workers over loopback gRPC"};
    int workers = 100, connections = 0, tile = 32, width = 512, height = 512;
    double unitSeconds = 3, seconds = 30;
    bool json = false, leaseCalls = false, pin = false;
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
    app.add_flag("--lease-calls", leaseCalls,
                 "Workers call LeaseWork for every unit and send no heartbeat with results "
                 "(by default they call as tessera-worker does)");
    app.add_flag("--pin", pin,
                 "The coordinator on CPU 0 alone and the fleet on the others, so that what the "
                 "fleet costs does not count in the coordinator's CPU (needs 2 CPUs or more)");
    app.add_flag("--json", json, "Print the figures as one JSON object");
    CLI11_PARSE(app, argc, argv);
    cpu_set_t fleetCpus;
    if (pin) {
        // The fleet's threads, all started after this, keep off CPU 0.
        CPU_ZERO(&fleetCpus);
        if (sched_getaffinity(0, sizeof fleetCpus, &fleetCpus) != 0 || !CPU_ISSET(0, &fleetCpus) ||
            CPU_COUNT(&fleetCpus) < 2) {
            fmt::print(stderr, "--pin needs CPU 0 and at least one other CPU\n");
            return 2;
        }
        CPU_CLR(0, &fleetCpus);
        if (sched_setaffinity(0, sizeof fleetCpus, &fleetCpus) != 0) {
            fmt::print(stderr, "--pin: sched_setaffinity: {}\n", std::strerror(errno));
            return 2;
        }
    }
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
    if (pin && !bench::pinProcess(pid, 0)) {
        fmt::print(stderr, "--pin: cannot move the coordinator to CPU 0\n");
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
    // A box filter of radius 0.5: tiles without a border, as bench::tileFor makes them.
    const std::string sceneText =
        "<scene><camera type=\"perspective\"><rfilter type=\"box\"/></camera></scene>";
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

    std::vector<std::unique_ptr<v1::WorkerService::Stub>> stubs;
    for (auto& ch : channels) stubs.push_back(v1::WorkerService::NewStub(ch));
    bench::SimFleet fleet(std::move(stubs), workers, unitSeconds, leaseCalls);
    const int registered = fleet.registerAll();
    // The measurement starts once the fleet is registered and ends when the last unit is in.
    const double cpu0 = processCpuSeconds(pid);
    const auto wall0 = Clock::now();
    fleet.run(wall0, start == "spread");
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const bench::SimFleet::Totals tot = fleet.stop();  // each completes the unit it holds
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
        {"workers_registered", registered},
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
        {"first_rpc_error", tot.firstError},
        {"heartbeats", tot.heartbeats},
        {"calls", tot.calls},
        {"calls_per_second", wall > 0 ? double(tot.calls) / wall : 0.0},
        {"lease_calls", leaseCalls},
        {"pinned", pin},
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
