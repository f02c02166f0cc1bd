// `tessera cancel JOB`: stop a job; its outstanding leases are revoked.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct CancelArgs {
    std::string job, address;
    bool json = false;
};

int cancelCmd(const CancelArgs& a) {
    FarmClient fc(a.address);
    v1::CancelJobRequest req;
    req.set_job_id(a.job);
    v1::CancelJobReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().CancelJob(ctx.get(), req, &rep), "CancelJob");
    if (a.json)
        std::printf("%s\n", farm::jobJson(fc.getJob(a.job)).dump(2).c_str());
    else
        std::printf("%s %s\n", a.job.c_str(), farm::stateName(rep.state()).c_str());
    return kOk;
}
}  // namespace

static void addCancelCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<CancelArgs>();
    CLI::App* c = app.add_subcommand("cancel", "Cancel a job");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return cancelCmd(*a); }); }; });
}

TESSERA_COMMAND(23, addCancelCommand);

}  // namespace tessera::cli
