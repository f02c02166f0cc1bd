// `tessera resume JOB`: a paused job leases units again, from where it was.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct ResumeArgs {
    std::string job, address;
    bool json = false;
};

int resumeCmd(const ResumeArgs& a) {
    FarmClient fc(a.address);
    v1::ResumeJobRequest req;
    req.set_job_id(a.job);
    v1::ResumeJobReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().ResumeJob(ctx.get(), req, &rep), "ResumeJob");
    const v1::JobInfo& j = rep.job();
    if (a.json)
        std::printf("%s\n", farm::jobJson(j).dump(2).c_str());
    else
        std::printf("%s %s: %u of %u units merged\n", a.job.c_str(),
                    farm::stateName(j.state()).c_str(), j.units_done(), j.units_total());
    return kOk;
}
}  // namespace

static void addResumeCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<ResumeArgs>();
    CLI::App* c = app.add_subcommand("resume", "Resume a paused job: it leases units again");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return resumeCmd(*a); }); }; });
}

TESSERA_COMMAND(33, addResumeCommand);

}  // namespace tessera::cli
