// `tessera extend JOB --spp N` / `--target-error E`: more samples for a queued, running,
// paused or done job. Its passes stay and new ones follow; the image equals one submitted
// with N spp from the start (same seed), to the order of the float sums.
#include "farm_client.h"

namespace tessera::cli {

namespace {
struct ExtendArgs {
    std::string job, address;
    uint64_t spp = 0;
    double targetError = 0;
    bool json = false;
};

int extendCmd(const ExtendArgs& a) {
    FarmClient fc(a.address);
    v1::ExtendJobRequest req;
    req.set_job_id(a.job);
    req.set_spp(a.spp);
    req.set_target_error(a.targetError);
    v1::ExtendJobReply rep;
    auto ctx = FarmClient::context(60);
    fc.check(fc.stub().ExtendJob(ctx.get(), req, &rep), "ExtendJob");
    const v1::JobInfo& j = rep.job();
    if (a.json) {
        std::printf("%s\n", farm::jobJson(j).dump(2).c_str());
    } else if (j.target_error() > 0) {
        std::printf("%s %s: target error %g, at most %llu spp, %u units (%u merged)\n",
                    a.job.c_str(), farm::stateName(j.state()).c_str(), j.target_error(),
                    (unsigned long long)j.spp(), j.units_total(), j.units_done());
    } else {
        std::printf("%s %s: %llu spp, %u passes, %u units (%u merged)\n", a.job.c_str(),
                    farm::stateName(j.state()).c_str(), (unsigned long long)j.spp(), j.passes(),
                    j.units_total(), j.units_done());
    }
    return kOk;
}
}  // namespace

static void addExtendCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<ExtendArgs>();
    CLI::App* c = app.add_subcommand(
        "extend",
        "Give a queued, running, paused or done job more samples: --spp N in total (passes "
        "are added, nothing is rendered again; the image equals a job submitted with N spp "
        "and the same seed), or a target-error job a lower --target-error");
    c->add_option("job", a->job, "Job id")->required();
    auto* spp = c->add_option("--spp", a->spp, "The new total samples per pixel")
                    ->check(CLI::PositiveNumber);
    auto* target = c->add_option("--target-error", a->targetError,
                                 "A target-error job's new, lower relMSE target")
                       ->check(CLI::PositiveNumber);
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Print the job as JSON");
    c->callback([a, spp, target, &run] {
        if (spp->count() == 0 && target->count() == 0)
            throw CLI::RequiredError("--spp or --target-error");
        run = [a] { return runFarmCommand([a] { return extendCmd(*a); }); };
    });
}

TESSERA_COMMAND(34, addExtendCommand);

}  // namespace tessera::cli
