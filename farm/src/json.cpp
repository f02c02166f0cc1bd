#include "tessera/farm/json.h"

#include <algorithm>
#include <cmath>

#include "tessera/farm/common.h"

namespace tessera::farm {

using json = nlohmann::json;

namespace {

// JSON has no NaN or infinity, and "not known" is null, not a sentinel.
json number(const std::optional<double>& v) {
    return v && std::isfinite(*v) ? json(*v) : json(nullptr);
}
json positive(double v) { return std::isfinite(v) && v > 0 ? json(v) : json(nullptr); }
json known(double v) { return std::isfinite(v) && v >= 0 ? json(v) : json(nullptr); }
json text(const std::string& s) { return s.empty() ? json(nullptr) : json(s); }

}  // namespace

JobProgress jobProgress(const v1::JobInfo& j) {
    JobProgress p;
    const double secs = j.render_seconds();
    const double total = j.units_total(), done = j.units_done();
    p.fraction = total > 0 ? done / total : 0.0;
    const double pixels = std::max(1.0, double(j.width()) * double(j.height()));
    if (secs > 0 && done > 0) {
        p.unitsPerSecond = done / secs;
        p.sppPerSecond = double(j.samples_total()) / pixels / secs;
    }
    const bool running = j.state() == v1::JOB_STATE_RUNNING;
    if (running && p.unitsPerSecond) p.etaSeconds = (total - done) / *p.unitsPerSecond;
    if (j.target_error() > 0) {
        p.byError = true;
        if (running) p.etaSeconds.reset();
        const double err = j.error_estimate();
        if (err > 0 && std::isfinite(err)) {
            // err ∝ 1/t: the job reaches its target at secs · err / target.
            p.fraction = std::max(p.fraction, std::min(1.0, j.target_error() / err));
            if (running && secs > 0) {
                double eta = std::max(0.0, secs * (err / j.target_error() - 1.0));
                if (p.unitsPerSecond) eta = std::min(eta, (total - done) / *p.unitsPerSecond);
                p.etaSeconds = eta;
            }
        }
    }
    if (j.state() == v1::JOB_STATE_DONE) {
        p.fraction = 1.0;
        p.etaSeconds = 0.0;
    }
    return p;
}

std::string workerModeName(v1::WorkerMode m) {
    switch (m) {
        case v1::WORKER_MODE_DRAIN: return "drain";
        case v1::WORKER_MODE_DISABLED: return "disabled";
        default: return "active";
    }
}

std::string workerStateName(const v1::WorkerInfo& w) {
    if (w.stopped()) return "stopped";
    if (!w.online()) return "offline";
    if (w.late()) return "late";
    if (w.mode() == v1::WORKER_MODE_DISABLED) return "disabled";
    if (w.mode() == v1::WORKER_MODE_DRAIN) return w.leases() > 0 ? "draining" : "drained";
    return w.leases() > 0 ? "busy" : "idle";
}

std::string unitStateName(v1::UnitState s) {
    switch (s) {
        case v1::UNIT_STATE_PENDING: return "pending";
        case v1::UNIT_STATE_LEASED: return "leased";
        case v1::UNIT_STATE_MERGING: return "merging";
        case v1::UNIT_STATE_DONE: return "done";
        case v1::UNIT_STATE_UNSCHEDULED: return "unscheduled";
        case v1::UNIT_STATE_FAILED: return "failed";
        default: return "unknown";
    }
}

v1::EstimateReliability toProto(ErrorEstimator::Reliability r) {
    switch (r) {
        case ErrorEstimator::Reliability::Reliable: return v1::ESTIMATE_RELIABILITY_RELIABLE;
        case ErrorEstimator::Reliability::TooFewGroups:
            return v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES;
        case ErrorEstimator::Reliability::HalvesDisagree:
            return v1::ESTIMATE_RELIABILITY_HALVES_DISAGREE;
    }
    return v1::ESTIMATE_RELIABILITY_UNSPECIFIED;
}

std::string estimateNote(v1::EstimateReliability r) {
    using R = ErrorEstimator::Reliability;
    switch (r) {
        case v1::ESTIMATE_RELIABILITY_RELIABLE: return reliabilityNote(R::Reliable);
        case v1::ESTIMATE_RELIABILITY_TOO_FEW_PASSES: return reliabilityNote(R::TooFewGroups);
        case v1::ESTIMATE_RELIABILITY_HALVES_DISAGREE: return reliabilityNote(R::HalvesDisagree);
        default: return "its reliability is not known";
    }
}

json jobJson(const v1::JobInfo& j) {
    const JobProgress p = jobProgress(j);
    const bool started = j.started_unix() > 0;
    const double pixels = std::max(1.0, double(j.width()) * double(j.height()));
    return json{
        {"id", j.job_id()},
        {"name", j.name()},
        {"owner", j.owner()},
        {"state", stateName(j.state())},
        {"priority", j.priority()},
        {"width", j.width()},
        {"height", j.height()},
        {"spp", j.spp()},
        {"spp_reached", j.spp_reached()},
        {"spp_max_reached", j.spp_max_reached()},
        {"spp_mean", double(j.samples_total()) / pixels},
        {"seed", j.seed()},
        {"tile_size", j.tile_size()},
        {"tiles", j.tiles()},
        {"passes", j.passes()},
        {"passes_done", j.passes_done()},
        {"units_total", j.units_total()},
        {"units_done", j.units_done()},
        {"units_leased", j.units_leased()},
        {"progress", p.fraction},
        {"units_per_second", number(p.unitsPerSecond)},
        {"spp_per_second", number(p.sppPerSecond)},
        {"eta_seconds", number(p.etaSeconds)},
        {"error_estimate", known(j.error_estimate())},
        {"estimate_reliable", j.error_estimate_reliability() == v1::ESTIMATE_RELIABILITY_RELIABLE},
        {"estimate_note", text(estimateNote(j.error_estimate_reliability()))},
        {"target_error", positive(j.target_error())},
        {"samples_total", j.samples_total()},
        {"invalid_samples", j.invalid_samples()},
        {"duplicates_dropped", j.duplicates_dropped()},
        {"failed_attempts", j.failed_attempts()},
        {"error", text(j.error())},
        {"storage_error", text(j.storage_error())},
        {"integrator", text(j.integrator_name())},
        {"submitted_unix", positive(j.submitted_unix())},
        {"started_unix", positive(j.started_unix())},
        {"finished_unix", positive(j.finished_unix())},
        {"render_seconds", started ? json(j.render_seconds()) : json(nullptr)},
        {"require_tags",
         json(std::vector<std::string>(j.require_tags().begin(), j.require_tags().end()))},
        {"waiting_reason", text(j.waiting_reason())},
        {"training_iterations", j.training_iterations()},
        {"training_iterations_done", j.training_iterations_done()},
        {"training_cpu_seconds", j.training_cpu_seconds()},
        {"training_guide_left_out", j.training_guide_left_out()},
    };
}

json workerJson(const v1::WorkerInfo& w, double nowUnix) {
    json jobs = json::array(), blocked = json::array(), tags = json::array();
    for (const auto& t : w.tags()) tags.push_back(t);
    for (const auto& id : w.job_ids()) jobs.push_back(id);
    for (const auto& id : w.blocklisted_job_ids()) blocked.push_back(id);
    const bool seen = w.last_seen_unix() > 0;
    return json{
        {"id", w.worker_id()},
        {"name", w.name()},
        {"state", workerStateName(w)},
        {"mode", workerModeName(w.mode())},
        {"threads", w.threads()},
        {"memory_bytes", w.memory_bytes()},
        {"version", w.version()},
        {"leases", w.leases()},
        {"jobs", jobs},
        {"units_done", w.units_done()},
        {"units_failed", w.units_failed()},
        {"last_heartbeat_unix", seen ? json(w.last_seen_unix()) : json(nullptr)},
        {"seconds_since_heartbeat",
         seen ? json(std::max(0.0, nowUnix - w.last_seen_unix())) : json(nullptr)},
        {"blocklisted_jobs", blocked},
        {"host", text(w.host_name())},
        {"cpu_model", text(w.cpu_model())},
        {"cores", w.cores() > 0 ? json(w.cores()) : json(nullptr)},
        {"isa", text(w.isa())},
        {"load", known(w.load())},
        {"tags", tags},
    };
}

json unitJson(const v1::UnitInfo& u) {
    json failures = json::array();
    for (const auto& a : u.failures())
        failures.push_back(json{{"worker", text(a.worker().empty() ? a.worker_id() : a.worker())},
                                {"error", a.error()},
                                {"time_unix", positive(a.time_unix())}});
    return json{
        {"unit", u.unit()},
        {"tile", u.tile()},
        {"pass", u.pass()},
        {"x0", u.rect().x0()},
        {"y0", u.rect().y0()},
        {"x1", u.rect().x1()},
        {"y1", u.rect().y1()},
        {"sample_begin", u.sample_begin()},
        {"sample_end", u.sample_end()},
        {"state", unitStateName(u.state())},
        {"attempts", u.attempts()},
        {"failures", failures},
        {"worker", text(u.worker())},
        {"render_seconds", positive(u.render_seconds())},
    };
}

json eventJson(const v1::WatchJobReply& e, const v1::JobInfo& job) {
    const bool unit = e.kind() == v1::EVENT_KIND_UNIT_DONE;
    const JobProgress p = jobProgress(job);
    return json{
        {"sequence", e.sequence()},
        {"kind", unit ? "unit" : "state"},
        {"state", stateName(e.state())},
        {"pass", unit ? json(e.pass()) : json(nullptr)},
        {"tile", unit ? json(e.tile()) : json(nullptr)},
        {"units_done", e.units_done()},
        {"units_total", e.units_total()},
        {"spp_reached", e.spp_reached()},
        {"error_estimate", known(e.error_estimate())},
        {"estimate_reliable", e.error_estimate_reliability() == v1::ESTIMATE_RELIABILITY_RELIABLE},
        {"estimate_note", text(estimateNote(e.error_estimate_reliability()))},
        {"progress", p.fraction},
        {"units_per_second", number(p.unitsPerSecond)},
        {"eta_seconds", number(p.etaSeconds)},
        {"message", e.message()},
        {"worker", text(e.worker())},
        {"time_unix", e.time_unix()},
    };
}

}  // namespace tessera::farm
