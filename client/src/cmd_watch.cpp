// `tessera watch JOB`: follow a job with a progress bar until it ends.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct WatchArgs {
    std::string job, address;
    bool json = false;
};

int watchCmd(const WatchArgs& a) {
    FarmClient fc(a.address);
    if (a.json) {
        // One JSON object per event, for scripts.
        v1::JobInfo fin = fc.watch(a.job, [](const v1::WatchJobReply& e, const v1::JobInfo&) {
            nlohmann::json o{{"sequence", e.sequence()},
                             {"kind", e.kind() == v1::EVENT_KIND_STATE ? "state" : "unit"},
                             {"state", farm::stateName(e.state())},
                             {"pass", e.pass()},
                             {"tile", e.tile()},
                             {"units_done", e.units_done()},
                             {"units_total", e.units_total()},
                             {"spp_reached", e.spp_reached()},
                             {"error_estimate", e.error_estimate()},
                             {"message", e.message()},
                             {"worker", e.worker()},
                             {"time_unix", e.time_unix()}};
            std::printf("%s\n", o.dump().c_str());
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
    CLI::App* c = app.add_subcommand("watch", "Follow a job's progress until it ends");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "One JSON object per event");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return watchCmd(*a); }); }; });
}

TESSERA_COMMAND(22, addWatchCommand);

}  // namespace tessera::cli
