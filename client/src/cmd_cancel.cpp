// `tessera cancel JOB`: stop a job; its outstanding leases are revoked. A job that had already
// ended (done, failed or cancelled) is left as it was: the command says so and exits 0, since
// nothing failed and the job is not running, which is what was asked.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct CancelArgs {
    std::string job, address;
    bool json = false;
};

int cancelCmd(const CancelArgs& a) {
    FarmClient fc(a.address);
    // The coordinator answers a cancel of an ended job with its state, as for one it stopped:
    // the state before tells them apart. A job that ends between the two calls answers with
    // done or failed, which says the same.
    const v1::JobState before = fc.getJob(a.job).state();
    v1::CancelJobRequest req;
    req.set_job_id(a.job);
    v1::CancelJobReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().CancelJob(ctx.get(), req, &rep), "CancelJob");
    const bool ended = farm::isTerminal(before) || rep.state() != v1::JOB_STATE_CANCELLED;
    const std::string state = farm::stateName(rep.state());
    if (a.json) {
        std::printf("%s\n", farm::jobJson(fc.getJob(a.job)).dump(2).c_str());
        if (ended)
            std::fprintf(stderr, "tessera: %s had already ended (%s): not cancelled\n",
                         a.job.c_str(), state.c_str());
    } else if (ended) {
        std::printf("%s %s: it had already ended, so it was not cancelled\n", a.job.c_str(),
                    state.c_str());
    } else {
        std::printf("%s %s\n", a.job.c_str(), state.c_str());
    }
    return kOk;
}
}  // namespace

static void addCancelCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<CancelArgs>();
    CLI::App* c = app.add_subcommand(
        "cancel", "Cancel a queued or running job (one that had already ended is left as it was)");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return cancelCmd(*a); }); }; });
}

TESSERA_COMMAND(23, addCancelCommand);

}  // namespace tessera::cli
