// `tessera status [JOB]`: one job in detail, or a summary of the farm.
#include <fmt/format.h>

#include <map>
#include <set>

#include "farm_client.h"

namespace tessera::cli {

void warnOfMixedVersions(const v1::ListWorkersReply& rep);  // cmd_workers.cpp

namespace {
struct StatusArgs {
    std::string job, address;
    bool json = false;
};

int status(const StatusArgs& a) {
    FarmClient fc(a.address);
    if (!a.job.empty()) {
        v1::JobInfo j = fc.getJob(a.job);
        if (a.json) {
            std::printf("%s\n", farm::jobJson(j).dump(2).c_str());
            return kOk;
        }
        const farm::JobProgress p = farm::jobProgress(j);
        fmt::print("job        {} ({})\n", j.job_id(), j.name());
        fmt::print(
            "state      {}{}\n", farm::stateName(j.state()),
            j.storage_error().empty() ? "" : " (stalled: the coordinator cannot write its state)");
        fmt::print("image      {}x{}, {} spp, seed {}, {}, priority {}\n", j.width(), j.height(),
                   j.spp(), j.seed(), j.integrator_name(), j.priority());
        fmt::print("units      {} tiles of {} px x {} passes = {}\n", j.tiles(), j.tile_size(),
                   j.passes(), j.units_total());
        if (j.training_iterations() > 0 && j.training_guide_left_out())
            fmt::print(
                "training   {} iterations run, {:.2f} CPU-s (before the image's units); the last "
                "one's guide did not pay: the image renders without a guide\n",
                j.training_iterations_done(), j.training_cpu_seconds());
        else if (j.training_iterations() > 0)
            fmt::print(
                "training   {} of {} iterations learnt, {:.2f} CPU-s (before the image's "
                "units)\n",
                j.training_iterations_done(), j.training_iterations(), j.training_cpu_seconds());
        fmt::print("progress   {} ({} leased)\n", progressText(j), j.units_leased());
        std::string time = fmt::format(
            "submitted {} ago", formatSeconds(std::max(0.0, farm::nowUnix() - j.submitted_unix())));
        if (j.started_unix() > 0) time += fmt::format(", {:.2f}s rendering", j.render_seconds());
        if (p.unitsPerSecond) time += fmt::format(", {:.2f} units/s", *p.unitsPerSecond);
        if (p.etaSeconds && j.state() == v1::JOB_STATE_RUNNING)
            time += fmt::format(", ETA {}", formatSeconds(*p.etaSeconds));
        fmt::print("time       {}\n", time);
        fmt::print("samples    {} ({:.2f} spp mean, {}–{} per tile)\n", j.samples_total(),
                   double(j.samples_total()) / std::max(1.0, double(j.width()) * j.height()),
                   j.spp_reached(), std::max(j.spp_reached(), j.spp_max_reached()));
        if (j.error_estimate() >= 0)
            fmt::print("error      estimated relMSE {:.4g} ({}){}\n", j.error_estimate(),
                       reliabilityText(j.error_estimate_reliability()),
                       j.target_error() > 0 ? fmt::format(", target {:.4g}", j.target_error())
                                            : std::string());
        else if (j.target_error() > 0)
            fmt::print("error      not estimated yet (target {:.4g})\n", j.target_error());
        fmt::print("dropped    {} late/duplicate results, {} failed attempts, {} invalid samples\n",
                   j.duplicates_dropped(), j.failed_attempts(), j.invalid_samples());
        if (!j.require_tags().empty())
            fmt::print("requires   workers with tags {}\n", fmt::join(j.require_tags(), ","));
        if (!j.waiting_reason().empty()) fmt::print("waiting    {}\n", j.waiting_reason());
        if (!j.error().empty()) fmt::print("failure    {}\n", j.error());
        if (!j.storage_error().empty())
            fmt::print(
                "storage    FAILING: {}; no units are handed out until the coordinator "
                "can write its state folder again\n",
                j.storage_error());
        return kOk;
    }
    v1::ListJobsReply jobs = fc.listJobs();
    v1::ListWorkersReply workers;
    {
        auto ctx = FarmClient::context(10);
        fc.check(fc.stub().ListWorkers(ctx.get(), {}, &workers), "ListWorkers");
    }
    std::map<std::string, int> byState;
    for (auto& j : jobs.jobs()) ++byState[farm::stateName(j.state())];
    int online = 0;
    std::set<std::string> versions;
    for (auto& w : workers.workers()) {
        online += w.online();
        if (w.online()) versions.insert(w.version());
    }
    warnOfMixedVersions(workers);
    if (a.json) {
        nlohmann::json o{{"coordinator", fc.address()},
                         {"jobs", byState},
                         {"workers_online", online},
                         {"workers_known", workers.workers_size()},
                         {"worker_versions", versions}};
        std::printf("%s\n", o.dump(2).c_str());
        return kOk;
    }
    fmt::print("coordinator {}: {} jobs", fc.address(), jobs.jobs_size());
    for (auto& [s, n] : byState) fmt::print(", {} {}", n, s);
    fmt::print("; {} of {} workers online\n", online, workers.workers_size());
    return kOk;
}
}  // namespace

static void addStatusCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<StatusArgs>();
    CLI::App* c = app.add_subcommand("status", "Show a job, or a summary of the farm");
    c->add_option("job", a->job, "Job id");
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json,
                "Machine-readable: the job as GET /api/jobs/ID, or the farm's summary");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return status(*a); }); }; });
}

TESSERA_COMMAND(21, addStatusCommand);

}  // namespace tessera::cli
