// `tessera workers`: the workers that registered with the coordinator, what they do now and
// the machines they run on.
#include <fmt/format.h>

#include <algorithm>
#include <set>

#include "farm_client.h"

namespace tessera::cli {

// Said on stderr by `tessera workers` and `tessera status`: a farm whose workers run
// different builds renders a job's tiles with different code.
void warnOfMixedVersions(const v1::ListWorkersReply& rep) {
    std::set<std::string> versions;
    for (auto& w : rep.workers())
        if (w.online()) versions.insert(w.version());
    if (versions.size() > 1)
        std::fprintf(stderr, "tessera: warning: the online workers run different versions: %s\n",
                     fmt::format("{}", fmt::join(versions, "; ")).c_str());
}

namespace {
struct WorkersArgs {
    std::string address;
    bool json = false, full = false;
};

std::string joined(const google::protobuf::RepeatedPtrField<std::string>& v) {
    return v.empty() ? std::string("-") : fmt::format("{}", fmt::join(v, ","));
}

std::string orDash(const std::string& s) { return s.empty() ? std::string("-") : s; }

// Memory in GiB, as a machine's is usually quoted.
std::string gib(uint64_t bytes) {
    return bytes ? fmt::format("{:.1f}G", double(bytes) / double(1ull << 30)) : std::string("-");
}

void printTable(const v1::ListWorkersReply& rep, double now, bool full) {
    // Columns as wide as their longest entry: worker ids, names and hosts vary in length.
    size_t idW = 6, nameW = 4, hostW = 4, verW = 7, tagW = 4;
    for (auto& w : rep.workers()) {
        idW = std::max(idW, w.worker_id().size());
        nameW = std::max(nameW, w.name().size());
        hostW = std::max(hostW, orDash(w.host_name()).size());
        verW = std::max(verW, orDash(w.version()).size());
        tagW = std::max(tagW, joined(w.tags()).size());
    }
    fmt::print("{:<{}} {:<{}} {:<9} {:<{}} {:>5} {:>5} {:>7} {:>6} {:>6} {:>7} {:<{}} {:<20} {}",
               "WORKER", idW, "NAME", nameW, "STATE", "HOST", hostW, "CORES", "LOAD", "THREADS",
               "DONE", "FAILED", "SEEN", "TAGS", tagW, "JOB", "BLOCKLISTED");
    if (full) fmt::print("  {:<{}} {:<6} {:>7} {}", "VERSION", verW, "ISA", "MEMORY", "CPU");
    fmt::print("\n");
    for (auto& w : rep.workers()) {
        const std::string load = w.load() >= 0 ? fmt::format("{:.2f}", w.load()) : "-";
        const std::string cores = w.cores() > 0 ? std::to_string(w.cores()) : "-";
        fmt::print(
            "{:<{}} {:<{}} {:<9} {:<{}} {:>5} {:>5} {:>7} {:>6} {:>6} {:>7} {:<{}} {:<20} {}",
            w.worker_id(), idW, w.name(), nameW, farm::workerStateName(w), orDash(w.host_name()),
            hostW, cores, load, w.threads(), w.units_done(), w.units_failed(),
            formatSeconds(std::max(0.0, now - w.last_seen_unix())), joined(w.tags()), tagW,
            joined(w.job_ids()), joined(w.blocklisted_job_ids()));
        if (full)
            fmt::print("  {:<{}} {:<6} {:>7} {}", orDash(w.version()), verW, orDash(w.isa()),
                       gib(w.memory_bytes()), orDash(w.cpu_model()));
        fmt::print("\n");
    }
}

int workersCmd(const WorkersArgs& a) {
    FarmClient fc(a.address);
    v1::ListWorkersReply rep;
    auto ctx = FarmClient::context(10);
    fc.check(fc.stub().ListWorkers(ctx.get(), {}, &rep), "ListWorkers");
    const double now = farm::nowUnix();
    warnOfMixedVersions(rep);
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (auto& w : rep.workers()) arr.push_back(farm::workerJson(w, now));
        std::printf("%s\n", nlohmann::json{{"workers", arr}}.dump(2).c_str());
        return kOk;
    }
    printTable(rep, now, a.full);
    return kOk;
}
}  // namespace

static void addWorkersCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<WorkersArgs>();
    CLI::App* c = app.add_subcommand(
        "workers",
        "List the farm's workers: state (idle, busy, draining, drained, disabled, late, "
        "offline, stopped), host, cores, load, tags, the job each works on, blocklists");
    addCoordinatorOption(c, a->address);
    c->add_flag("--json", a->json, "Machine-readable: {\"workers\": [...]}, as GET /api/workers");
    c->add_flag("--long,-l", a->full, "Also each worker's version, Embree ISA, memory and CPU");
    c->callback(
        [a, &run] { run = [a] { return runFarmCommand([a] { return workersCmd(*a); }); }; });
}

TESSERA_COMMAND(26, addWorkersCommand);

}  // namespace tessera::cli
