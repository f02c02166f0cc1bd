// `tessera pause JOB`: a queued or running job leases no more units until it is resumed;
// the units its workers hold are still merged.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct PauseArgs {
    std::string job, address;
    bool json = false;
};

int pauseCmd(const PauseArgs& a) {
    FarmClient fc(a.address);
    v1::PauseJobRequest req;
    req.set_job_id(a.job);
    v1::PauseJobReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().PauseJob(ctx.get(), req, &rep), "PauseJob");
    const v1::JobInfo& j = rep.job();
    if (a.json)
        std::printf("%s\n", farm::jobJson(j).dump(2).c_str());
    else
        std::printf("%s %s: %u of %u units merged, %u still out are merged when they return\n",
                    a.job.c_str(), farm::stateName(j.state()).c_str(), j.units_done(),
                    j.units_total(), j.units_leased());
    return kOk;
}
}  // namespace

static void addPauseCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<PauseArgs>();
    CLI::App* c = app.add_subcommand(
        "pause",
        "Pause a queued or running job: it leases no more units (those out are still merged) "
        "until `tessera resume`; it stays paused across coordinator restarts");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return pauseCmd(*a); }); }; });
}

TESSERA_COMMAND(32, addPauseCommand);

}  // namespace tessera::cli
