// Coordinator merge throughput: many simulated workers lease units and return pre-encoded
// tiles as fast as they can; reports tiles merged per second. In process (the scheduler and
// merge alone) or over gRPC on loopback (--grpc: the whole worker path, serialisation
// included). The tiles are encoded before the clock starts: workers cost nothing here.
#include <fmt/format.h>
#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "coordinator.h"
#include "journal.h"
#include "services.h"
#include "tessera/build_info.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/tiling.h"
#include "tessera/weighted_tile.h"

using namespace tessera;
using namespace tessera::coord;

int main(int argc, char** argv) {
    CLI::App app{"Coordinator merge throughput with simulated workers"};
    int workers = 16, width = 1920, height = 1080, tile = 32, border = 2;
    uint64_t spp = 8, passSpp = 1;
    bool useGrpc = false, noFsync = false, sharedChannel = false;
    double checkpointSeconds = 30;
    std::string state = "merge-bench-state", jsonPath;
    app.add_option("--workers", workers);
    app.add_option("--width", width);
    app.add_option("--height", height);
    app.add_option("--tile", tile);
    app.add_option("--border", border, "Filter border of the simulated tiles");
    app.add_option("--spp", spp);
    app.add_option("--pass-spp", passSpp);
    app.add_flag("--grpc", useGrpc, "Go through the gRPC worker service on loopback");
    app.add_option("--state", state);
    app.add_flag("--shared-channel", sharedChannel,
                 "All simulated workers on one gRPC connection (as this bench first did)");
    app.add_option("--checkpoint-seconds", checkpointSeconds,
                   "How often the running job is checkpointed (the coordinator's default: 30)");
    app.add_flag("--no-fsync", noFsync,
                 "Journal records written but never synced (the cost of durability, measured)");
    app.add_option("--json", jsonPath, "Also write the figures to this file as JSON");
    CLI11_PARSE(app, argc, argv);
    spdlog::set_level(spdlog::level::warn);

    std::filesystem::remove_all(state);
    CoordinatorOptions o;
    o.stateDir = state;
    o.fsync = !noFsync;
    o.checkpointEvery = std::chrono::milliseconds(int64_t(checkpointSeconds * 1000));
    Coordinator c(o, std::make_unique<MemoryStateStore>());
    // The coordinator takes the filter from the scene file: a box whose border is --border.
    const std::string sceneText = fmt::format(
        "<scene><camera type=\"perspective\"><rfilter type=\"box\"><float name=\"radius\" "
        "value=\"{}\"/></rfilter></camera></scene>",
        border + 0.5);
    Digest scene = digestOf(sceneText);
    c.blobs().put(scene, sceneText);

    // Pre-encode one tile per (tile, pass).
    auto tiles = makeTiles(width, height, tile);
    auto passes = makePasses(spp, passSpp);
    std::vector<std::string> encoded(tiles.size() * passes.size());
    for (size_t p = 0; p < passes.size(); ++p)
        for (size_t t = 0; t < tiles.size(); ++t) {
            WeightedTile w;
            w.allocate(tiles[t], border, width, height);
            w.sampleBegin = passes[p].begin;
            w.sampleEnd = passes[p].end;
            // Noise-like values, so that the EXR compresses like a rendered tile. The weight
            // stays positive, as in any pixel samples landed on: the coordinator refuses
            // colour without weight.
            uint32_t h = uint32_t(p * 7919 + t * 104729 + 1);
            for (size_t i = 0; i < w.pixelCount(); ++i) {
                for (int ch = 0; ch < 4; ++ch) {
                    h ^= h << 13, h ^= h >> 17, h ^= h << 5;
                    w.rgbw[i * 4 + ch] = (ch == 3 ? 0.5f : 0.0f) + float(h & 0xffff) / 65536.0f;
                }
                w.count[i] = uint32_t(passes[p].count());
            }
            encoded[p * tiles.size() + t] = encodeTileExr(w);
        }
    size_t bytes = 0;
    for (auto& e : encoded) bytes += e.size();

    std::unique_ptr<CoordinatorServer> server;
    if (useGrpc) server = startServer(c, "127.0.0.1:0");
    // One connection per simulated worker, as real workers (one process each) have; on
    // loopback the shared one measured the same within the noise.
    auto connect = [&](int i) {
        grpc::ChannelArguments args;
        args.SetMaxSendMessageSize(farm::kMaxMessageBytes);
        args.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
        if (!sharedChannel) {
            args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
            args.SetInt("tessera.bench.worker", i);  // distinct args: no channel reuse
        }
        return grpc::CreateCustomChannel(fmt::format("127.0.0.1:{}", server->port),
                                         grpc::InsecureChannelCredentials(), args);
    };

    v1::JobSpec s;
    s.mutable_manifest()->mutable_scene()->set_path("scene.xml");
    *s.mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(scene);
    s.set_width(width);
    s.set_height(height);
    s.set_spp(spp);
    s.set_pass_spp(passSpp);
    s.set_tile_size(tile);
    std::string job;
    if (!c.submit(s, &job).ok()) return 1;

    std::atomic<size_t> merged{0}, dropped{0};
    auto cpuSeconds = [] {
        rusage u;
        getrusage(RUSAGE_SELF, &u);
        return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
               1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    };
    const double cpu0 = cpuSeconds();
    const uint64_t syncs0 = Journal::totalSyncs();
    auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> ths;
    for (int i = 0; i < workers; ++i)
        ths.emplace_back([&, i] {
            v1::RegisterWorkerRequest rr;
            rr.set_name(fmt::format("sim-{}", i));
            rr.set_version(fullVersion());
            std::unique_ptr<v1::WorkerService::Stub> stub;
            std::string id;
            if (useGrpc) {
                stub = v1::WorkerService::NewStub(connect(i));
                grpc::ClientContext ctx;
                v1::RegisterWorkerReply rep;
                if (!stub->RegisterWorker(&ctx, rr, &rep).ok()) return;
                id = rep.worker_id();
            } else {
                v1::RegisterWorkerReply rep;
                c.registerWorker(rr, &rep);
                id = rep.worker_id();
            }
            for (;;) {
                v1::LeaseWorkRequest lr;
                lr.set_worker_id(id);
                lr.set_wait_ms(0);
                v1::LeaseWorkReply l;
                if (useGrpc) {
                    grpc::ClientContext ctx;
                    if (!stub->LeaseWork(&ctx, lr, &l).ok()) return;
                } else if (!c.lease(id, std::chrono::milliseconds(0), &l).ok()) {
                    return;
                }
                if (!l.has_work()) return;
                v1::CompleteWorkRequest cr;
                cr.set_worker_id(id);
                cr.set_lease_id(l.lease_id());
                cr.set_tile_exr(encoded[l.unit().unit()]);
                v1::CompleteWorkReply rep;
                grpc::Status st;
                if (useGrpc) {
                    grpc::ClientContext ctx;
                    st = stub->CompleteWork(&ctx, cr, &rep);
                } else {
                    st = c.complete(cr, &rep);
                }
                if (!st.ok()) return;
                (rep.merged() ? merged : dropped)++;
            }
        });
    for (auto& t : ths) t.join();
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = cpuSeconds() - cpu0;
    v1::JobInfo info;
    c.getJob(job, &info);
    fmt::print(
        "{} simulated workers ({}), {}x{} image, {} tiles x {} passes = {} units, "
        "{:.1f} KiB per tile EXR\n",
        workers, useGrpc ? "gRPC loopback" : "in process", width, height, tiles.size(),
        passes.size(), encoded.size(), double(bytes) / encoded.size() / 1024);
    fmt::print(
        "merged {} ({} dropped) in {:.3f} s: {:.0f} tiles/s; job {} (includes writing the "
        "final EXR + PNG)\n",
        merged.load(), dropped.load(), secs, merged.load() / secs, farm::stateName(info.state()));
    // CPU time moves less than wall time on a shared machine; it includes the simulated
    // workers' side of each call (gRPC client), so it overstates the coordinator's own.
    fmt::print("CPU {:.3f} s ({:.0f} us per tile, all threads of this process)\n", cpu,
               1e6 * cpu / std::max<size_t>(1, merged.load()));
    const uint64_t syncs = Journal::totalSyncs() - syncs0;
    fmt::print("journal: {} fdatasync calls for {} merges{}\n", syncs, merged.load(),
               noFsync ? " (--no-fsync)" : "");
    if (!jsonPath.empty()) {
        nlohmann::json j = {
            {"workers", workers},      {"grpc", useGrpc},
            {"width", width},          {"height", height},
            {"tiles", tiles.size()},   {"passes", passes.size()},
            {"units", encoded.size()}, {"mean_tile_bytes", double(bytes) / double(encoded.size())},
            {"merged", merged.load()}, {"dropped", dropped.load()},
            {"seconds", secs},         {"tiles_per_second", merged.load() / secs},
            {"cpu_seconds", cpu},      {"fdatasyncs", syncs},
            {"fsync", !noFsync},       {"job_state", farm::stateName(info.state())}};
        std::ofstream(jsonPath) << j.dump(2) << "\n";
    }
    if (server) server->server->Shutdown();
    c.shutdown();
    std::filesystem::remove_all(state);
    return info.state() == v1::JOB_STATE_DONE ? 0 : 1;
}
