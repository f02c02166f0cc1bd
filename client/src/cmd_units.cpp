// `tessera units JOB`: a job's units (tile x pass) with their state, attempts and errors.
#include <fmt/format.h>
#include <time.h>

#include "farm_client.h"
#include "tessera/farm/unit_log_json.h"

namespace tessera::cli {

namespace {
struct UnitsArgs {
    std::string job, address;
    bool failed = false, json = false;
    uint32_t limit = 0, offset = 0;
    int64_t logUnit = -1;  // --log: this unit's log instead of the list
};

// `units JOB --log UNIT`: what the workers logged while rendering the unit, attempt by attempt.
int unitLogCmd(const UnitsArgs& a) {
    FarmClient fc(a.address);
    v1::GetUnitLogRequest req;
    req.set_job_id(a.job);
    req.set_unit(uint32_t(a.logUnit));
    v1::GetUnitLogReply rep;
    auto ctx = FarmClient::context(30);
    fc.check(fc.stub().GetUnitLog(ctx.get(), req, &rep), "GetUnitLog");
    if (a.json) {
        std::printf("%s\n", farm::unitLogJson(a.job, req.unit(), rep).dump(2).c_str());
        return kOk;
    }
    if (rep.attempts().empty()) {
        fmt::print("unit {} of {} has no log yet: no attempt of it has come back from a worker\n",
                   req.unit(), a.job);
        return kOk;
    }
    for (const v1::UnitLogAttempt& at : rep.attempts()) {
        const time_t t = time_t(at.time_unix());
        tm utc{};
        gmtime_r(&t, &utc);
        char when[32];
        strftime(when, sizeof(when), "%Y-%m-%dT%H:%M:%SZ", &utc);
        fmt::print("== unit {}, attempt {} on {}: {} at {}{}\n", req.unit(), at.attempt(),
                   at.worker().empty() ? "-" : at.worker(), at.failed() ? "failed" : "rendered",
                   when, at.cut() ? " (log cut to what the coordinator keeps)" : "");
        fmt::print("{}", at.text());
        if (!at.text().empty() && at.text().back() != '\n') fmt::print("\n");
    }
    return kOk;
}

int unitsCmd(const UnitsArgs& a) {
    if (a.logUnit >= 0) return unitLogCmd(a);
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
    c->add_option("--log", a->logUnit,
                  "Print what the workers logged while rendering unit UNIT (warnings, errors, "
                  "invalid samples, timings), one section per attempt")
        ->check(CLI::Range(int64_t(0), int64_t(UINT32_MAX)))
        ->type_name("UNIT");
    c->add_flag("--json", a->json,
                "Machine-readable: {\"units\": [...], \"total\": N}, as GET /api/jobs/ID/units "
                "(with --log: {\"attempts\": [...]}, as GET /api/jobs/ID/units/U/log)");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return unitsCmd(*a); }); }; });
}

TESSERA_COMMAND(30, addUnitsCommand);

}  // namespace tessera::cli
