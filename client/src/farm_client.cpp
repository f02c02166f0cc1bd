#include "farm_client.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "progress.h"
#include "tessera/convergence.h"
#include "tessera/error.h"
#include "tessera/farm/json.h"
#include "tessera/farm/security_cli.h"

namespace tessera::cli {

FarmClient::FarmClient(const std::string& address) : address_(address) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(farm::kMaxMessageBytes);
    args.SetMaxSendMessageSize(farm::kMaxMessageBytes);
    try {
        channel_ = farm::makeChannel(address, securityFlags().resolve(), args);
    } catch (const Error& e) {
        throw FarmError(kUsage, e.what());
    }
    stub_ = v1::ClientService::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> FarmClient::context(double seconds) {
    auto ctx = std::make_unique<grpc::ClientContext>();
    if (seconds > 0)
        ctx->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::milliseconds(int64_t(seconds * 1000)));
    return ctx;
}

namespace {

// What a call does, as a user reads it: errors name the action, never the RPC.
std::string actionOf(const std::string& rpc) {
    static const std::map<std::string, std::string> kActions = {
        {"GetJob", "reading the job"},
        {"ListJobs", "listing the jobs"},
        {"GetConvergenceLog", "reading the convergence log"},
        {"WatchJob", "watching the job"},
        {"FetchResult", "sending the image"},
        {"CancelJob", "cancelling the job"},
        {"DeleteJob", "deleting the job"},
        {"SetJobPriority", "setting the priority"},
        {"RetryJob", "retrying the job"},
        {"PauseJob", "pausing the job"},
        {"ResumeJob", "resuming the job"},
        {"ExtendJob", "extending the job"},
        {"ListUnits", "listing the units"},
        {"ListWorkers", "listing the workers"},
        {"ClearBlocklist", "clearing the blocklist"},
        {"SetWorkerMode", "changing the worker's mode"},
        {"UploadBlobs", "taking the scene's files"},
        {"FindMissingBlobs", "checking the scene's files"},
        {"SubmitJob", "taking the job"},
    };
    auto it = kActions.find(rpc);
    return it != kActions.end() ? it->second : rpc;
}

}  // namespace

void FarmClient::check(const grpc::Status& s, const std::string& rpc) const {
    if (s.ok()) return;
    const std::string what = actionOf(rpc);
    switch (s.error_code()) {
        case grpc::StatusCode::UNAVAILABLE:
        case grpc::StatusCode::DEADLINE_EXCEEDED:
            // The coordinator's own answers carry details (services.h, answered()); gRPC's
            // statuses for a channel that failed or a deadline that passed have none.
            if (s.error_details().empty())
                throw FarmError(kUnreachable,
                                fmt::format("cannot reach the coordinator at {} ({}): {}", address_,
                                            what, s.error_message()));
            throw FarmError(kFailed, fmt::format("the coordinator at {} cannot do {} now: {}",
                                                 address_, what, s.error_message()));
        case grpc::StatusCode::UNAUTHENTICATED:
        case grpc::StatusCode::PERMISSION_DENIED:
            throw FarmError(kFailed, fmt::format("the coordinator at {} refused {}: {} (see "
                                                 "--token-file / $TESSERA_CLIENT_TOKEN)",
                                                 address_, what, s.error_message()));
        case grpc::StatusCode::INVALID_ARGUMENT: throw FarmError(kUsage, s.error_message());
        case grpc::StatusCode::NOT_FOUND: throw FarmError(kNotFound, s.error_message());
        default: throw FarmError(kFailed, s.error_message());
    }
}

v1::JobInfo FarmClient::getJob(const std::string& id) {
    v1::GetJobRequest req;
    req.set_job_id(id);
    v1::GetJobReply rep;
    auto ctx = context(10);
    check(stub_->GetJob(ctx.get(), req, &rep), "GetJob");
    return rep.job();
}

v1::ListJobsReply FarmClient::listJobs() {
    v1::ListJobsReply all;
    v1::ListJobsRequest req;
    do {
        v1::ListJobsReply page;
        auto ctx = context(10);
        check(stub_->ListJobs(ctx.get(), req, &page), "ListJobs");
        for (auto& j : *page.mutable_jobs()) *all.add_jobs() = std::move(j);
        req.set_page_token(page.next_page_token());
    } while (!req.page_token().empty());
    return all;
}

void FarmClient::fetchLog(const std::string& id, const std::string& csvPath,
                          const std::string& imageName) {
    v1::GetConvergenceLogRequest req;
    req.set_job_id(id);
    v1::GetConvergenceLogReply rep;
    auto ctx = context(60);
    check(stub_->GetConvergenceLog(ctx.get(), req, &rep), "GetConvergenceLog");
    // Through the format's one reader and writer, so that what is written is a valid log.
    const std::string part = csvPath + ".part";
    if (auto dir = std::filesystem::path(csvPath).parent_path(); !dir.empty())
        std::filesystem::create_directories(dir);
    {
        std::ofstream o(part, std::ios::binary);
        o << rep.csv();
        if (!o) throw FarmError(kFailed, fmt::format("cannot write {}", part));
    }
    ConvergenceLog log;
    try {
        log = readConvergenceLog(part);
    } catch (const Error& e) {
        std::filesystem::remove(part);
        throw FarmError(kFailed,
                        fmt::format("the convergence log of {} is not valid: {}", id, e.what()));
    }
    std::filesystem::remove(part);
    log.meta.image = imageName;
    ConvergenceLogWriter w(csvPath, log.meta);
    for (const ConvergenceRecord& r : log.records) w.append(r);
}

std::string logPathBeside(const std::string& exr) {
    return std::filesystem::path(exr).replace_extension("").string() + ".convergence.csv";
}

v1::JobInfo FarmClient::watch(
    const std::string& id,
    const std::function<void(const v1::WatchJobReply&, const v1::JobInfo&)>& onEvent) {
    uint64_t last = 0;
    int failures = 0;
    v1::JobInfo info = getJob(id);
    for (;;) {
        v1::WatchJobRequest req;
        req.set_job_id(id);
        req.set_from_sequence(last);
        auto ctx = context(0);
        auto reader = stub_->WatchJob(ctx.get(), req);
        v1::WatchJobReply ev;
        while (reader->Read(&ev)) {
            failures = 0;
            last = ev.sequence();
            if (ev.kind() == v1::EVENT_KIND_STATE && ev.state() != info.state()) {
                // Started, or ended: the record has the start time and final counters.
                v1::JobInfo fresh = getJob(id);
                fresh.set_state(ev.state());
                info = fresh;
            }
            info.set_state(ev.state());
            info.set_units_done(ev.units_done());
            info.set_units_total(ev.units_total());
            info.set_spp_reached(ev.spp_reached());
            info.set_error_estimate(ev.error_estimate());
            info.set_error_estimate_reliability(ev.error_estimate_reliability());
            // Time since the job started, on the coordinator's clock (the event's time): a
            // watcher that joins mid-job sees the job's own rate, not its own.
            if (info.started_unix() > 0 && !farm::isTerminal(ev.state()))
                info.set_render_seconds(std::max(0.0, ev.time_unix() - info.started_unix()));
            onEvent(ev, info);
        }
        grpc::Status s = reader->Finish();
        if (s.ok()) return getJob(id);
        if (s.error_code() != grpc::StatusCode::UNAVAILABLE || ++failures > 20)
            check(s, "WatchJob");
        std::this_thread::sleep_for(std::chrono::milliseconds(250 * failures));
    }
}

uint64_t FarmClient::fetch(const std::string& id, bool partial, v1::ResultFormat format,
                           const std::string& path, bool* final) {
    v1::FetchResultRequest req;
    req.set_job_id(id);
    req.set_partial(partial);
    req.set_format(format);
    auto ctx = context(300);
    auto reader = stub_->FetchResult(ctx.get(), req);
    std::string data;
    v1::FetchResultReply chunk;
    uint64_t spp = 0;
    bool first = true, fin = false;
    while (reader->Read(&chunk)) {
        if (first) {
            spp = chunk.spp_reached();
            fin = chunk.final();
            first = false;
        }
        data += chunk.data();
    }
    const grpc::Status st = reader->Finish();
    // A job that is still going has no final image yet: name the flag that fetches its image
    // so far.
    if (!partial && st.error_code() == grpc::StatusCode::FAILED_PRECONDITION &&
        !farm::isTerminal(getJob(id).state()))
        throw FarmError(
            kFailed, fmt::format("{}: fetch its image so far with --partial", st.error_message()));
    check(st, "FetchResult");
    if (auto dir = std::filesystem::path(path).parent_path(); !dir.empty())
        std::filesystem::create_directories(dir);
    std::string tmp = path + ".part";
    {
        std::ofstream out(tmp, std::ios::binary);
        out.write(data.data(), std::streamsize(data.size()));
        if (!out) throw FarmError(kFailed, fmt::format("cannot write {}", path));
    }
    std::filesystem::rename(tmp, path);
    if (final) *final = fin;
    return spp;
}

farm::SecurityFlags& securityFlags() {
    // One command per process, so one set of connection flags.
    static farm::SecurityFlags flags;
    return flags;
}

void addCoordinatorOption(CLI::App* c, std::string& address) {
    address = farm::defaultCoordinatorAddress();
    c->add_option("--coordinator", address,
                  fmt::format("Coordinator address (default: $TESSERA_COORDINATOR, else "
                              "127.0.0.1:{})",
                              farm::kDefaultPort));
    farm::addSecurityOptions(c, securityFlags(), "TESSERA_CLIENT_TOKEN");
}

int runFarmCommand(const std::function<int()>& f) {
    try {
        return f();
    } catch (const FarmError& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return e.code();
    }
}

std::string progressText(const v1::JobInfo& j) {
    const farm::JobProgress p = farm::jobProgress(j);
    // A target-error job's units are its spp cap: it ends when the error is reached, mostly
    // long before, so its percentage follows the error.
    std::string units = p.byError
                            ? fmt::format("{} units (at most {})", j.units_done(), j.units_total())
                            : fmt::format("{}/{} units", j.units_done(), j.units_total());
    std::string spp = p.byError && j.spp_max_reached() > j.spp_reached()
                          ? fmt::format("{}-{} spp", j.spp_reached(), j.spp_max_reached())
                          : fmt::format("{} spp", j.spp_reached());
    return fmt::format("{:.0f}% {}/{} passes {} {}", p.fraction * 100, j.passes_done(), j.passes(),
                       units, spp);
}

std::string reliabilityText(v1::EstimateReliability r) {
    return r == v1::ESTIMATE_RELIABILITY_RELIABLE ? "reliable"
                                                  : "not reliable: " + farm::estimateNote(r);
}

std::string formatSeconds(double s) {
    if (!(s >= 0)) return "-";
    if (s < 60) return fmt::format("{:.1f}s", s);
    if (s < 3600) return fmt::format("{}m{:02}s", int(s / 60), int(s) % 60);
    if (s < 86400) return fmt::format("{}h{:02}m", int(s / 3600), int(s / 60) % 60);
    return fmt::format("{}d{:02}h", int(s / 86400), int(s / 3600) % 24);
}

v1::JobInfo watchWithProgress(FarmClient& fc, const std::string& id) {
    ProgressBar bar(id);
    const bool tty = isatty(fileno(stderr)) != 0;
    uint64_t lastSpp = UINT64_MAX;
    v1::JobInfo fin = fc.watch(id, [&](const v1::WatchJobReply& e, const v1::JobInfo& j) {
        const farm::JobProgress p = farm::jobProgress(j);
        std::string extra =
            fmt::format("{}/{} units {} spp", j.units_done(), j.units_total(), j.spp_reached());
        if (p.unitsPerSecond) extra += fmt::format(" {:.1f} units/s", *p.unitsPerSecond);
        if (e.error_estimate() >= 0)
            extra += fmt::format(" err~{:.3g} ({})", e.error_estimate(),
                                 reliabilityText(e.error_estimate_reliability()));
        if (tty) {
            bar.update(p.fraction, extra, j.render_seconds(), p.etaSeconds);
        } else if (e.kind() == v1::EVENT_KIND_STATE ||
                   (e.kind() == v1::EVENT_KIND_UNIT_DONE && j.spp_reached() != lastSpp)) {
            std::string eta = p.etaSeconds && !farm::isTerminal(e.state())
                                  ? " ETA " + formatSeconds(*p.etaSeconds)
                                  : std::string();
            std::fprintf(stderr, "%s: %s %s%s\n", id.c_str(), farm::stateName(e.state()).c_str(),
                         extra.c_str(), eta.c_str());
        }
        lastSpp = j.spp_reached();
    });
    bar.finish();
    return fin;
}

int exitForJob(const v1::JobInfo& j) {
    if (j.state() == v1::JOB_STATE_DONE) return kOk;
    if (j.state() == v1::JOB_STATE_FAILED)
        std::fprintf(stderr, "tessera: job %s failed: %s\n", j.job_id().c_str(), j.error().c_str());
    else
        std::fprintf(stderr, "tessera: job %s is %s\n", j.job_id().c_str(),
                     farm::stateName(j.state()).c_str());
    return kFailed;
}

}  // namespace tessera::cli
