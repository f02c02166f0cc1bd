// `tessera workers`: the workers that registered with the coordinator, what they do now.
#include <fmt/format.h>

#include <algorithm>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct WorkersArgs {
    std::string address;
    bool json = false;
};

int workersCmd(const WorkersArgs& a) {
    FarmClient fc(a.address);
    v1::ListWorkersReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().ListWorkers(ctx.get(), {}, &rep), "ListWorkers");
    const double now = farm::nowUnix();
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (auto& w : rep.workers()) arr.push_back(farm::workerJson(w, now));
        std::printf("%s\n", nlohmann::json{{"workers", arr}}.dump(2).c_str());
        return kOk;
    }
    // Columns as wide as their longest entry: worker ids and names vary in length.
    size_t idW = 6, nameW = 4;
    for (auto& w : rep.workers()) {
        idW = std::max(idW, w.worker_id().size());
        nameW = std::max(nameW, w.name().size());
    }
    fmt::print("{:<{}} {:<{}} {:<9} {:>7} {:>6} {:>6} {:>7} {:<20} {}\n", "WORKER", idW, "NAME",
               nameW, "STATE", "THREADS", "DONE", "FAILED", "SEEN", "JOB", "BLOCKLISTED");
    for (auto& w : rep.workers()) {
        std::string jobs =
            w.job_ids_size() ? fmt::format("{}", fmt::join(w.job_ids(), ",")) : std::string("-");
        std::string blocked = w.blocklisted_job_ids_size()
                                  ? fmt::format("{}", fmt::join(w.blocklisted_job_ids(), ","))
                                  : std::string("-");
        fmt::print("{:<{}} {:<{}} {:<9} {:>7} {:>6} {:>6} {:>7} {:<20} {}\n", w.worker_id(), idW,
                   w.name(), nameW, farm::workerStateName(w), w.threads(), w.units_done(),
                   w.units_failed(), formatSeconds(std::max(0.0, now - w.last_seen_unix())), jobs,
                   blocked);
    }
    return kOk;
}
}  // namespace

static void addWorkersCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<WorkersArgs>();
    CLI::App* c = app.add_subcommand(
        "workers",
        "List the farm's workers: state (idle, busy, draining, drained, disabled, "
        "offline, stopped), the job each works on, blocklists");
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Machine-readable: {\"workers\": [...]}, as GET /api/workers");
    c->callback(
        [a, &run] { run = [a] { return runFarmCommand([a] { return workersCmd(*a); }); }; });
}

TESSERA_COMMAND(26, addWorkersCommand);

}  // namespace tessera::cli
