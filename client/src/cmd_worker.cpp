// `tessera worker drain|disable|enable|unblock WORKER`: control one worker (by id or name).
#include <fmt/format.h>

#include <utility>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct WorkerArgs {
    std::string action, worker, address, job;
    bool json = false;
};

// The worker `idOrName` names, as the coordinator matched it (the id itself, else the
// workers of that name: the one online, else the one seen last), so that --json's `id` is a
// worker id as everywhere else. A name that matches none keeps the name (nothing was cleared).
v1::WorkerInfo resolveWorker(FarmClient& fc, const std::string& idOrName) {
    v1::ListWorkersReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().ListWorkers(ctx.get(), {}, &rep), "ListWorkers");
    const v1::WorkerInfo* best = nullptr;
    for (const v1::WorkerInfo& w : rep.workers()) {
        if (w.worker_id() == idOrName) return w;
        if (w.name() != idOrName) continue;
        if (!best || std::pair(w.online(), w.last_seen_unix()) >
                         std::pair(best->online(), best->last_seen_unix()))
            best = &w;
    }
    if (best) return *best;
    v1::WorkerInfo none;
    none.set_worker_id(idOrName);
    none.set_name(idOrName);
    return none;
}

int workerCmd(const WorkerArgs& a) {
    FarmClient fc(a.address);
    const double now = farm::nowUnix();
    if (a.action == "unblock") {
        v1::ClearBlocklistRequest req;
        req.set_worker(a.worker);
        req.set_job_id(a.job);
        v1::ClearBlocklistReply rep;
        auto ctx = FarmClient::context(10);
        fc.check(fc.stub().ClearBlocklist(ctx.get(), req, &rep), "ClearBlocklist");
        if (a.json) {
            nlohmann::json jobs = nlohmann::json::array();
            for (const auto& j : rep.job_ids()) jobs.push_back(j);
            const v1::WorkerInfo w = resolveWorker(fc, a.worker);
            std::printf("%s\n",
                        nlohmann::json{{"id", w.worker_id()}, {"name", w.name()}, {"jobs", jobs}}
                            .dump(2)
                            .c_str());
        } else if (rep.job_ids_size() == 0) {
            std::printf("%s was blocklisted from no job%s\n", a.worker.c_str(),
                        a.job.empty() ? "" : (" " + a.job).c_str());
        } else {
            std::printf("%s may take units of %s again\n", a.worker.c_str(),
                        fmt::format("{}", fmt::join(rep.job_ids(), ", ")).c_str());
        }
        return kOk;
    }
    v1::SetWorkerModeRequest req;
    req.set_worker(a.worker);
    req.set_mode(a.action == "drain"     ? v1::WORKER_MODE_DRAIN
                 : a.action == "disable" ? v1::WORKER_MODE_DISABLED
                                         : v1::WORKER_MODE_ACTIVE);
    v1::SetWorkerModeReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().SetWorkerMode(ctx.get(), req, &rep), "SetWorkerMode");
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (const auto& w : rep.workers()) arr.push_back(farm::workerJson(w, now));
        std::printf("%s\n", nlohmann::json{{"workers", arr}}.dump(2).c_str());
        return kOk;
    }
    for (const auto& w : rep.workers())
        std::printf("%s (%s) %s\n", w.name().c_str(), w.worker_id().c_str(),
                    farm::workerStateName(w).c_str());
    return kOk;
}
}  // namespace

static void addWorkerCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<WorkerArgs>();
    CLI::App* c = app.add_subcommand(
        "worker", "Control a worker by id or name: drain, disable, enable, unblock");
    c->require_subcommand(1);
    struct Action {
        const char* name;
        const char* help;
    };
    for (const Action& act :
         {Action{"drain", "Let it finish the units it holds, then take no more"},
          Action{"disable", "Take no more units, and give back the ones it holds"},
          Action{"enable", "Take units again (after drain or disable)"},
          Action{"unblock",
                 "Clear its blocklist, so that jobs it failed on give it units again"}}) {
        CLI::App* s = c->add_subcommand(act.name, act.help);
        s->add_option("worker", a->worker,
                      "Worker id or name (a name covers every worker "
                      "registered under it)")
            ->required();
        addCoordinatorOption(s, a->address);
        if (std::string(act.name) == "unblock")
            s->add_option("--job", a->job, "Only for this job (default: every job)");
        s->add_flag("--json", a->json, "Machine-readable output");
        std::string name = act.name;
        s->callback([a, name, &run] {
            a->action = name;
            run = [a] { return runFarmCommand([a] { return workerCmd(*a); }); };
        });
    }
}

TESSERA_COMMAND(31, addWorkerCommand);

}  // namespace tessera::cli
