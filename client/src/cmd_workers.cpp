// `tessera workers`: the workers that registered with the coordinator.
#include <fmt/format.h>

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
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (auto& w : rep.workers()) arr.push_back(toJson(w));
        std::printf("%s\n", arr.dump(2).c_str());
        return kOk;
    }
    fmt::print("{:<16} {:<24} {:<8} {:>7} {:>6} {:>6} {:>6}\n", "WORKER", "NAME", "STATUS",
               "THREADS", "LEASES", "DONE", "FAILED");
    for (auto& w : rep.workers())
        fmt::print("{:<16} {:<24} {:<8} {:>7} {:>6} {:>6} {:>6}\n", w.worker_id(), w.name(),
                   w.online() ? "online" : "offline", w.threads(), w.leases(), w.units_done(),
                   w.units_failed());
    return kOk;
}
}  // namespace

static void addWorkersCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<WorkersArgs>();
    CLI::App* c = app.add_subcommand("workers", "List the farm's workers");
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Machine-readable output");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return workersCmd(*a); }); }; });
}

TESSERA_COMMAND(26, addWorkersCommand);

}  // namespace tessera::cli
