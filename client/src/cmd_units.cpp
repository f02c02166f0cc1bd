// `tessera units JOB`: a job's units (tile x pass) with their state, attempts and errors.
#include <fmt/format.h>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct UnitsArgs {
    std::string job, address;
    bool failed = false, json = false;
    uint32_t limit = 0, offset = 0;
};

int unitsCmd(const UnitsArgs& a) {
    FarmClient fc(a.address);
    v1::ListUnitsRequest req;
    req.set_job_id(a.job);
    req.set_failed_only(a.failed);
    req.set_limit(a.limit);
    req.set_offset(a.offset);
    v1::ListUnitsReply rep;
    auto ctx = FarmClient::context(30);
    fc.check(fc.stub().ListUnits(ctx.get(), req, &rep), "ListUnits");
    if (a.json) {
        nlohmann::json arr = nlohmann::json::array();
        for (const auto& u : rep.units()) arr.push_back(farm::unitJson(u));
        std::printf("%s\n", nlohmann::json{{"units", arr}, {"total", rep.total()}}.dump(2).c_str());
        return kOk;
    }
    fmt::print("{:>6} {:>5} {:>5} {:>13} {:<11} {:>8} {:<20} {:>8} {}\n", "UNIT", "TILE", "PASS",
               "SAMPLES", "STATE", "ATTEMPTS", "WORKER", "SECONDS", "LAST ERROR");
    for (const auto& u : rep.units()) {
        std::string err = u.failures_size() ? u.failures(u.failures_size() - 1).error() : "";
        fmt::print("{:>6} {:>5} {:>5} {:>13} {:<11} {:>8} {:<20} {:>8} {}\n", u.unit(), u.tile(),
                   u.pass(), fmt::format("[{},{})", u.sample_begin(), u.sample_end()),
                   farm::unitStateName(u.state()), u.attempts(),
                   u.worker().empty() ? "-" : u.worker(),
                   u.render_seconds() > 0 ? fmt::format("{:.2f}", u.render_seconds()) : "-",
                   err.empty() ? "-" : err);
    }
    if (uint32_t(rep.units_size()) < rep.total())
        fmt::print(stderr, "({} of {} units shown: --offset / --limit)\n", rep.units_size(),
                   rep.total());
    return kOk;
}
}  // namespace

static void addUnitsCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<UnitsArgs>();
    CLI::App* c = app.add_subcommand(
        "units",
        "List a job's units (tile x pass): state, failed attempts and their errors, "
        "the worker that holds or rendered each");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_flag("--failed", a->failed, "Only units with failed attempts");
    c->add_option("--limit", a->limit, "At most N units")->check(positive());
    c->add_option("--offset", a->offset, "Skip the first N");
    c->add_flag("--json", a->json,
                "Machine-readable: {\"units\": [...], \"total\": N}, as GET /api/jobs/ID/units");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return unitsCmd(*a); }); }; });
}

TESSERA_COMMAND(30, addUnitsCommand);

}  // namespace tessera::cli
