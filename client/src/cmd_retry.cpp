// `tessera retry JOB`: put a failed or cancelled job back in the queue.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct RetryArgs {
    std::string job, address;
    bool json = false;
};

int retryCmd(const RetryArgs& a) {
    FarmClient fc(a.address);
    v1::RetryJobRequest req;
    req.set_job_id(a.job);
    v1::RetryJobReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().RetryJob(ctx.get(), req, &rep), "RetryJob");
    if (a.json)
        std::printf("%s\n", farm::jobJson(rep.job()).dump(2).c_str());
    else
        std::printf("%s %s: it starts over, %u units\n", a.job.c_str(),
                    farm::stateName(rep.job().state()).c_str(), rep.job().units_total());
    return kOk;
}
}  // namespace

static void addRetryCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<RetryArgs>();
    CLI::App* c = app.add_subcommand(
        "retry",
        "Queue a failed or cancelled job again; it starts over (an ended job keeps no "
        "merge buffers), every unit with fresh attempts");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return retryCmd(*a); }); }; });
}

TESSERA_COMMAND(28, addRetryCommand);

}  // namespace tessera::cli
