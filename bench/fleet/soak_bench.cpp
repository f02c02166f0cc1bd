// The soak: many small jobs through one real tessera-coordinator process (over gRPC on
// loopback, simulated workers that return real tile EXRs at once), each job with its own
// scene blob. Samples the coordinator's RSS and the size of its state folder every so many
// finished jobs and says whether both stayed flat once finished jobs reached the retention
// limit (--retain-jobs, passed to the coordinator): what a long-running farm needs.
#include <fmt/format.h>
#include <grpcpp/grpcpp.h>
#include <sys/stat.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "bench_process.h"
#include "tessera/build_info.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/v1/client.grpc.pb.h"
#include "tessera/v1/worker.grpc.pb.h"

namespace {

namespace fs = std::filesystem;
using namespace tessera;
using Clock = std::chrono::steady_clock;

struct FolderSize {
    uint64_t bytes = 0, files = 0;
};

// Bytes the folder's files take on disk (allocated blocks, as du counts them), and how many.
FolderSize folderSize(const fs::path& dir) {
    FolderSize s;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
         it.increment(ec)) {
        struct stat st {};
        if (lstat(it->path().c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
        s.bytes += uint64_t(st.st_blocks) * 512;
        ++s.files;
    }
    return s;
}

struct Sample {
    uint64_t jobsDone = 0;
    double seconds = 0, rssMiB = 0;
    FolderSize state;
    uint64_t jobsKept = 0;  // jobs the coordinator still lists
};

// Growth from the sample `from` to the last one, judged on the envelope: the highest sample
// of the later half of those samples minus the highest of the earlier half. Retention and
// checkpoints run on a timer, so the state folder and the RSS are a sawtooth between the
// retained jobs and those plus what ended since the last pass; a trend line through a few
// samples depends on where they fall in it, while the peaks of a bounded sawtooth stay level
// and those of a leak climb.
struct Peaks {
    double early = 0, late = 0;
    double growth() const { return late - early; }
};

Peaks peaksAfter(const std::vector<Sample>& v, size_t from, double (*y)(const Sample&)) {
    if (v.size() < from + 2) return {};
    const size_t mid = from + (v.size() - from) / 2;
    Peaks p{y(v[from]), y(v[mid])};
    for (size_t i = from; i < mid; ++i) p.early = std::max(p.early, y(v[i]));
    for (size_t i = mid; i < v.size(); ++i) p.late = std::max(p.late, y(v[i]));
    return p;
}

double rssOf(const Sample& s) { return s.rssMiB; }
double stateOf(const Sample& s) { return double(s.state.bytes) / (1 << 20); }

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Many small jobs through one coordinator: is its memory and state flat?"};
    int jobs = 10000, workers = 4, window = 32, size = 64, tile = 32, spp = 2;
    int sampleEvery = 1000, retainJobs = 100;
    double retainSeconds = 0, tolerance = 0.10, slackRssMiB = 8, slackStateMiB = 2;
    bool json = false;
    std::string coordinatorPath, state;
    app.add_option("--jobs", jobs, "Jobs to run through the coordinator")
        ->check(CLI::Range(1, 10000000));
    app.add_option("--workers", workers, "Simulated workers (threads)")->check(CLI::Range(1, 256));
    app.add_option("--window", window, "Jobs submitted and not finished at any time")
        ->check(CLI::Range(1, 100));
    app.add_option("--size", size, "Side of each job's image")->check(CLI::Range(8, 1024));
    app.add_option("--tile", tile, "Tile size")->check(CLI::Range(8, 256));
    app.add_option("--spp", spp, "Samples per pixel, one pass each")->check(CLI::Range(1, 64));
    app.add_option("--sample-every", sampleEvery, "Sample after every this many finished jobs")
        ->check(CLI::Range(1, 10000000));
    app.add_option("--retain-jobs", retainJobs,
                   "The coordinator's --retain-jobs (-1: leave the flag out)");
    app.add_option("--retain-seconds", retainSeconds,
                   "The coordinator's --retain-seconds (0: leave the flag out)");
    app.add_option("--tolerance", tolerance,
                   "Flat: from the first sample after the retention limit to the last, the "
                   "peak of the later half of the samples exceeds that of the earlier half by "
                   "at most this fraction of the earlier peak plus the slack");
    app.add_option("--slack-rss-mib", slackRssMiB, "RSS growth always tolerated");
    app.add_option("--slack-state-mib", slackStateMiB, "State folder growth always tolerated");
    app.add_option("--coordinator", coordinatorPath,
                   "tessera-coordinator to run (default: the one beside this program)");
    app.add_option("--state", state, "Scratch folder (default: a new temporary one)");
    app.add_flag("--json", json, "Print the figures as one JSON object");
    CLI11_PARSE(app, argc, argv);

    const fs::path self = fs::read_symlink("/proc/self/exe");
    if (coordinatorPath.empty())
        coordinatorPath = (self.parent_path() / "tessera-coordinator").string();
    const bool ownState = state.empty();
    if (ownState)
        state = (fs::temp_directory_path() / fmt::format("tessera-soak-{}", getpid())).string();
    fs::remove_all(state);
    fs::create_directories(state);
    const fs::path stateDir = fs::path(state) / "s";
    std::vector<std::string> args = {"--state", stateDir.string(),       "--log-level",
                                     "warn",    "--max-jobs-per-client", "1000"};
    if (retainJobs >= 0) args.insert(args.end(), {"--retain-jobs", std::to_string(retainJobs)});
    // Done jobs keep no final merge state (kept a while for `tessera extend`): what is
    // measured is what an ended job keeps for good.
    args.insert(args.end(), {"--extend-seconds", "0"});
    if (retainSeconds > 0)
        args.insert(args.end(), {"--retain-seconds", fmt::format("{}", retainSeconds)});
    std::string error;
    auto coordinator =
        std::make_unique<bench::CoordinatorProcess>(coordinatorPath, args, fs::path(state), &error);
    auto cleanup = [&] {
        coordinator.reset();
        if (ownState) fs::remove_all(state);
    };
    if (!coordinator->port()) {
        fmt::print(stderr, "{}\n", error);
        cleanup();
        return 1;
    }
    const pid_t pid = coordinator->pid();
    grpc::ChannelArguments ca;
    ca.SetMaxSendMessageSize(farm::kMaxMessageBytes);
    ca.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
    auto channel = grpc::CreateCustomChannel(fmt::format("127.0.0.1:{}", coordinator->port()),
                                             grpc::InsecureChannelCredentials(), ca);
    auto client = v1::ClientService::NewStub(channel);

    const uint32_t unitsPerJob =
        uint32_t(((size + tile - 1) / tile) * ((size + tile - 1) / tile) * spp);
    std::mutex mu;
    std::condition_variable cv;
    std::map<std::string, uint32_t> merged;  // unfinished jobs: units merged so far
    uint64_t jobsDone = 0, rpcErrors = 0, unitsMerged = 0;
    std::vector<std::string> ids;  // in submission order
    std::atomic<bool> stop{false};

    // Workers: lease, return the tile at once; a job is done when its last unit is merged
    // (the coordinator finishes it inside that call).
    std::vector<std::thread> threads;
    for (int i = 0; i < workers; ++i)
        threads.emplace_back([&, i] {
            auto stub = v1::WorkerService::NewStub(channel);
            std::string id;
            {
                v1::RegisterWorkerRequest r;
                r.set_name(fmt::format("soak-{}", i));
                r.set_threads(1);
                r.set_version(fullVersion());  // workers of this build: no mismatch
                v1::RegisterWorkerReply rep;
                grpc::ClientContext ctx;
                if (!stub->RegisterWorker(&ctx, r, &rep).ok()) {
                    std::lock_guard<std::mutex> g(mu);
                    ++rpcErrors;
                    return;
                }
                id = rep.worker_id();
            }
            while (!stop) {
                v1::LeaseWorkRequest lr;
                lr.set_worker_id(id);
                lr.set_wait_ms(200);
                v1::LeaseWorkReply l;
                {
                    grpc::ClientContext ctx;
                    if (!stub->LeaseWork(&ctx, lr, &l).ok()) {
                        std::lock_guard<std::mutex> g(mu);
                        ++rpcErrors;
                        continue;
                    }
                }
                if (!l.has_work()) continue;
                v1::CompleteWorkRequest cr;
                cr.set_worker_id(id);
                cr.set_lease_id(l.lease_id());
                cr.set_tile_exr(bench::tileFor(l.unit()));
                cr.set_render_seconds(0.001);
                v1::CompleteWorkReply rep;
                grpc::ClientContext ctx;
                grpc::Status st = stub->CompleteWork(&ctx, cr, &rep);
                std::lock_guard<std::mutex> g(mu);
                if (!st.ok()) {
                    ++rpcErrors;
                } else if (rep.merged()) {
                    ++unitsMerged;
                    auto m = merged.find(l.unit().job_id());
                    if (m != merged.end() && ++m->second == unitsPerJob) {
                        merged.erase(m);
                        ++jobsDone;
                        cv.notify_all();
                    }
                }
            }
        });

    auto upload = [&](const std::string& text, const Digest& d) {
        grpc::ClientContext ctx;
        v1::UploadBlobsReply rep;
        auto w = client->UploadBlobs(&ctx, &rep);
        v1::UploadBlobsRequest r;
        *r.mutable_digest() = farm::toProto(d);
        r.set_data(text);
        w->Write(r);
        w->WritesDone();
        return w->Finish();
    };
    auto jobsKept = [&] {
        uint64_t n = 0;
        std::string token;
        do {
            v1::ListJobsRequest r;
            r.set_page_token(token);
            v1::ListJobsReply rep;
            grpc::ClientContext ctx;
            if (!client->ListJobs(&ctx, r, &rep).ok()) return n;
            n += uint64_t(rep.jobs_size());
            token = rep.next_page_token();
        } while (!token.empty());
        return n;
    };
    std::vector<Sample> samples;
    const auto t0 = Clock::now();
    auto sample = [&](uint64_t done) {
        Sample s;
        s.jobsDone = done;
        s.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
        s.rssMiB = bench::statusMiB(pid, "VmRSS");
        s.state = folderSize(stateDir);
        s.jobsKept = jobsKept();
        samples.push_back(s);
    };
    sample(0);

    std::string failure;
    uint64_t submitted = 0, nextSample = uint64_t(sampleEvery);
    while (failure.empty()) {
        std::unique_lock<std::mutex> lk(mu);
        cv.wait_for(lk, std::chrono::milliseconds(100), [&] {
            return jobsDone >= nextSample || submitted - jobsDone < uint64_t(window);
        });
        const uint64_t done = jobsDone;
        if (done >= uint64_t(jobs)) break;
        if (done >= nextSample) {
            lk.unlock();
            sample(done);
            nextSample += uint64_t(sampleEvery);
            continue;
        }
        if (submitted >= uint64_t(jobs) || submitted - done >= uint64_t(window)) continue;
        lk.unlock();
        // Each job its own scene: blobs that no job references any more must go too.
        // A box filter of radius 0.5: tiles without a border, as bench::tileFor makes them.
        const std::string text = fmt::format(
            "<scene><camera type=\"perspective\"><rfilter type=\"box\"/></camera></scene>\n"
            "<!-- soak job {} -->\n",
            submitted);
        const Digest d = digestOf(text);
        if (grpc::Status st = upload(text, d); !st.ok()) {
            failure = "upload: " + st.error_message();
            break;
        }
        v1::SubmitJobRequest r;
        v1::JobSpec* s = r.mutable_spec();
        s->mutable_manifest()->mutable_scene()->set_path("scene.xml");
        *s->mutable_manifest()->mutable_scene()->mutable_digest() = farm::toProto(d);
        s->set_width(size);
        s->set_height(size);
        s->set_spp(uint64_t(spp));
        s->set_pass_spp(1);
        s->set_tile_size(tile);
        s->set_name(fmt::format("soak-{}", submitted));
        grpc::ClientContext ctx;
        v1::SubmitJobReply rep;
        // Under the lock: a worker may merge the job's first unit before the reply is read.
        lk.lock();
        if (grpc::Status st = client->SubmitJob(&ctx, r, &rep); !st.ok()) {
            failure = "submit: " + st.error_message();
            break;
        }
        merged[rep.job_id()] = 0;
        ids.push_back(rep.job_id());
        ++submitted;
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    if (failure.empty()) sample(uint64_t(jobs));
    stop = true;
    for (auto& t : threads) t.join();

    // What retention must give: the newest finished jobs still answer, the oldest are
    // unknown (NOT_FOUND), for status and for fetch alike.
    auto known = [&](const std::string& id) {
        v1::GetJobRequest r;
        r.set_job_id(id);
        v1::GetJobReply rep;
        grpc::ClientContext ctx;
        return client->GetJob(&ctx, r, &rep).error_code();
    };
    auto fetchable = [&](const std::string& id) {
        v1::FetchResultRequest r;
        r.set_job_id(id);
        grpc::ClientContext ctx;
        auto reader = client->FetchResult(&ctx, r);
        v1::FetchResultReply rep;
        uint64_t bytes = 0;
        while (reader->Read(&rep)) bytes += rep.data().size();
        grpc::Status st = reader->Finish();
        return st.ok() && bytes > 0 ? grpc::StatusCode::OK : st.error_code();
    };
    bool newestKept = true, oldestGone = true;
    if (!ids.empty()) {
        newestKept = known(ids.back()) == grpc::StatusCode::OK &&
                     fetchable(ids.back()) == grpc::StatusCode::OK;
        if (retainJobs >= 0 && ids.size() > size_t(retainJobs) + size_t(window))
            oldestGone = known(ids.front()) == grpc::StatusCode::NOT_FOUND &&
                         fetchable(ids.front()) == grpc::StatusCode::NOT_FOUND;
    }
    const double cpu = bench::processCpuSeconds(pid), hwm = bench::statusMiB(pid, "VmHWM");
    const int exitCode = coordinator->stop();

    // Flatness is judged from the first sample at which at least the retained jobs plus the
    // window had finished (retention is then at its limit) to the end.
    const uint64_t limit = uint64_t(std::max(retainJobs, 0) + window);
    size_t from = samples.size() - 1;
    for (size_t i = 0; i < samples.size(); ++i)
        if (samples[i].jobsDone >= limit && samples[i].jobsDone > 0) {
            from = i;
            break;
        }
    const Peaks rss = peaksAfter(samples, from, rssOf), st = peaksAfter(samples, from, stateOf);
    const Sample& base = samples[from];
    const bool rssFlat = rss.growth() <= rss.early * tolerance + slackRssMiB;
    const bool stateFlat = st.growth() <= st.early * tolerance + slackStateMiB;
    const bool judged = from + 1 < samples.size();
    const bool ok = failure.empty() && judged && rssFlat && stateFlat && newestKept && oldestGone &&
                    exitCode == 0;

    nlohmann::json js = nlohmann::json::array();
    for (const Sample& s : samples)
        js.push_back({{"jobs_done", s.jobsDone},
                      {"seconds", s.seconds},
                      {"coordinator_rss_mib", s.rssMiB},
                      {"state_mib", double(s.state.bytes) / (1 << 20)},
                      {"state_files", s.state.files},
                      {"jobs_kept", s.jobsKept}});
    nlohmann::json out = {
        {"jobs", jobs},
        {"jobs_done", jobsDone},
        {"units_per_job", unitsPerJob},
        {"units_merged", unitsMerged},
        {"workers", workers},
        {"window", window},
        {"retain_jobs", retainJobs},
        {"retain_seconds", retainSeconds},
        {"seconds", wall},
        {"jobs_per_second", wall > 0 ? double(jobsDone) / wall : 0.0},
        {"coordinator_cpu_seconds", cpu},
        {"coordinator_peak_rss_mib", hwm},
        {"samples", js},
        {"judged_from_jobs", base.jobsDone},
        {"rss_growth_mib", rss.growth()},
        {"state_growth_mib", st.growth()},
        {"rss_flat", rssFlat},
        {"state_flat", stateFlat},
        {"newest_job_kept", newestKept},
        {"oldest_job_gone", oldestGone},
        {"rpc_errors", rpcErrors},
        {"coordinator_exit", exitCode},
        {"failure", failure},
        {"verdict", ok ? "flat" : (judged ? "growing or failed" : "too few samples")},
    };
    cleanup();
    if (json) {
        fmt::print("{}\n", out.dump());
    } else {
        for (const Sample& s : samples)
            fmt::print(
                "{:>8} jobs  {:7.1f} s  RSS {:7.1f} MiB  state {:8.2f} MiB in {} files, "
                "{} jobs kept\n",
                s.jobsDone, s.seconds, s.rssMiB, double(s.state.bytes) / (1 << 20), s.state.files,
                s.jobsKept);
        fmt::print(
            "from {} jobs on, later peak minus earlier: RSS {:+.1f} MiB, state {:+.2f} "
            "MiB: {}{}\n",
            base.jobsDone, rss.growth(), st.growth(), ok ? "flat" : "NOT flat",
            failure.empty() ? "" : " (" + failure + ")");
    }
    return ok ? 0 : 3;
}
