// `tessera priority JOB N`: change a queued or running job's priority (higher runs first).
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct PriorityArgs {
    std::string job, address;
    int priority = 0;
    bool json = false;
};

int priorityCmd(const PriorityArgs& a) {
    FarmClient fc(a.address);
    v1::SetJobPriorityRequest req;
    req.set_job_id(a.job);
    req.set_priority(a.priority);
    v1::SetJobPriorityReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().SetJobPriority(ctx.get(), req, &rep), "SetJobPriority");
    if (a.json)
        std::printf("%s\n", farm::jobJson(rep.job()).dump(2).c_str());
    else
        std::printf("%s priority %d\n", a.job.c_str(), rep.job().priority());
    return kOk;
}
}  // namespace

static void addPriorityCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<PriorityArgs>();
    CLI::App* c = app.add_subcommand(
        "priority", "Change a queued or running job's priority; its pending units follow it");
    c->add_option("job", a->job, "Job id")->required();
    c->add_option("priority", a->priority, "New priority (higher runs first)")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback(
        [a, &run] { run = [a] { return runFarmCommand([a] { return priorityCmd(*a); }); }; });
}

TESSERA_COMMAND(27, addPriorityCommand);

}  // namespace tessera::cli
