// `tessera delete JOB...`: forget jobs, their records and result files.
#include <nlohmann/json.hpp>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct DeleteArgs {
    std::vector<std::string> jobs;
    std::string address;
    bool json = false;
};

int deleteCmd(const DeleteArgs& a) {
    FarmClient fc(a.address);
    nlohmann::json out = nlohmann::json::array();
    for (const std::string& id : a.jobs) {
        v1::DeleteJobRequest req;
        req.set_job_id(id);
        v1::DeleteJobReply rep;
        auto ctx = FarmClient::context(30);
        fc.check(fc.stub().DeleteJob(ctx.get(), req, &rep), "DeleteJob");
        const std::string was = farm::stateName(rep.state());
        if (a.json)
            out.push_back({{"id", id}, {"deleted", true}, {"state", was}});
        else
            std::printf("%s deleted (was %s)\n", id.c_str(), was.c_str());
    }
    if (a.json) std::printf("%s\n", nlohmann::json{{"deleted", out}}.dump(2).c_str());
    return kOk;
}
}  // namespace

static void addDeleteCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<DeleteArgs>();
    CLI::App* c =
        app.add_subcommand("delete",
                           "Delete jobs with their results and records (a queued or running job is "
                           "cancelled first)");
    c->add_option("job", a->jobs, "Job ids")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Machine-readable output");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return deleteCmd(*a); }); }; });
}

TESSERA_COMMAND(29, addDeleteCommand);

}  // namespace tessera::cli
