// `tessera jobs [--state S] [--limit N]`: the jobs the coordinator knows, oldest first.
#include <fmt/format.h>

#include <algorithm>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct JobsArgs {
    std::string address;
    std::vector<std::string> states;
    size_t limit = 0;
    bool json = false;
};

int jobsCmd(const JobsArgs& a) {
    FarmClient fc(a.address);
    v1::ListJobsReply rep = fc.listJobs();
    std::vector<const v1::JobInfo*> jobs;
    for (const auto& j : rep.jobs())
        if (a.states.empty() || std::find(a.states.begin(), a.states.end(),
                                          farm::stateName(j.state())) != a.states.end())
            jobs.push_back(&j);
    // --limit keeps the newest, still listed oldest first.
    if (a.limit && jobs.size() > a.limit) jobs.erase(jobs.begin(), jobs.end() - long(a.limit));
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (const auto* j : jobs) arr.push_back(farm::jobJson(*j));
        std::printf("%s\n", nlohmann::json{{"jobs", arr}}.dump(2).c_str());
        return kOk;
    }
    const double now = farm::nowUnix();
    // Columns as wide as their longest entry (job names are the user's).
    size_t idW = 3, nameW = 4, ownerW = 5;
    for (const auto* j : jobs) {
        idW = std::max(idW, j->job_id().size());
        nameW = std::max(nameW, j->name().size());
        ownerW = std::max(ownerW, j->owner().size());
    }
    fmt::print("{:<{}} {:<10} {:>4} {:>6} {:<{}} {:<{}} {:>7} {}\n", "JOB", idW, "STATE", "PRIO",
               "AGE", "NAME", nameW, "OWNER", ownerW, "ETA", "PROGRESS");
    for (const auto* j : jobs) {
        const farm::JobProgress p = farm::jobProgress(*j);
        fmt::print(
            "{:<{}} {:<10} {:>4} {:>6} {:<{}} {:<{}} {:>7} {}\n", j->job_id(), idW,
            farm::stateName(j->state()), j->priority(),
            formatSeconds(std::max(0.0, now - j->submitted_unix())), j->name(), nameW,
            j->owner().empty() ? "-" : j->owner(), ownerW,
            // An ended job has nothing left to wait for: no ETA, as the dashboard.
            p.etaSeconds && !farm::isTerminal(j->state()) ? formatSeconds(*p.etaSeconds) : "-",
            progressText(*j));
    }
    return kOk;
}
}  // namespace

static void addJobsCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<JobsArgs>();
    CLI::App* c = app.add_subcommand("jobs", "List the farm's jobs, oldest first, with their age");
    addCoordinatorOption(c, a->address);
    c->add_option("--state", a->states, "Only jobs in these states (repeat or comma-separate)")
        ->delimiter(',')
        ->check(CLI::IsMember({"queued", "running", "paused", "done", "failed", "cancelled"}));
    c->add_option("--limit", a->limit, "Only the N newest of them")->check(positive());
    c->add_flag("--json", a->json, "Machine-readable: {\"jobs\": [...]}, as GET /api/jobs");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return jobsCmd(*a); }); }; });
}

TESSERA_COMMAND(25, addJobsCommand);

}  // namespace tessera::cli
