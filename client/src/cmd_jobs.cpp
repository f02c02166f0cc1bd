// `tessera jobs`: every job the coordinator knows.
#include <fmt/format.h>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct JobsArgs {
    std::string address;
    bool json = false;
};

int jobsCmd(const JobsArgs& a) {
    FarmClient fc(a.address);
    v1::ListJobsReply rep = fc.listJobs();
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (auto& j : rep.jobs()) arr.push_back(toJson(j));
        std::printf("%s\n", arr.dump(2).c_str());
        return kOk;
    }
    fmt::print("{:<20} {:<10} {:>4} {:<20} {}\n", "JOB", "STATE", "PRIO", "NAME", "PROGRESS");
    for (auto& j : rep.jobs())
        fmt::print("{:<20} {:<10} {:>4} {:<20} {}\n", j.job_id(), farm::stateName(j.state()),
                   j.priority(), j.name(), progressText(j));
    return kOk;
}
}  // namespace

static void addJobsCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<JobsArgs>();
    CLI::App* c = app.add_subcommand("jobs", "List the farm's jobs");
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Machine-readable output");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return jobsCmd(*a); }); }; });
}

TESSERA_COMMAND(25, addJobsCommand);

}  // namespace tessera::cli
