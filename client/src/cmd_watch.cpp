// `tessera watch JOB`: follow a job with a progress bar until it ends.
#include <fmt/format.h>

#include "farm_client.h"
#include "interrupt.h"

namespace tessera::cli {

namespace {
struct WatchArgs {
    std::string job, address;
    bool json = false;
};

int watchCmd(const WatchArgs& a) {
    FarmClient fc(a.address);
    fc.getJob(a.job);  // an unknown id is an error before anything is printed
    onInterrupt(
        fmt::format("stopped watching; job {} goes on (tessera watch {} / tessera "
                    "fetch {})",
                    a.job, a.job, a.job));
    if (a.json) {
        // One JSON object per event, for scripts.
        v1::JobInfo fin = fc.watch(a.job, [](const v1::WatchJobReply& e, const v1::JobInfo& j) {
            std::printf("%s\n", farm::eventJson(e, j).dump().c_str());
            std::fflush(stdout);
        });
        return fin.state() == v1::JOB_STATE_DONE ? int(kOk) : int(kFailed);
    }
    v1::JobInfo fin = watchWithProgress(fc, a.job);
    std::printf("%s %s %s\n", fin.job_id().c_str(), farm::stateName(fin.state()).c_str(),
                progressText(fin).c_str());
    return exitForJob(fin);
}
}  // namespace

static void addWatchCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<WatchArgs>();
    CLI::App* c = app.add_subcommand(
        "watch", "Follow a job until it ends: progress, rate and ETA from the job's start");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json,
                "One JSON object per event (progress, units_per_second, eta_seconds; null "
                "where not known)");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return watchCmd(*a); }); }; });
}

TESSERA_COMMAND(22, addWatchCommand);

}  // namespace tessera::cli
