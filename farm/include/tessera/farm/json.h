// The one JSON shape of jobs, workers, units and progress events, shared by the `tessera`
// CLI (`--json`) and the coordinator's /api/: the same names everywhere, null where a value
// is not known (never -1 or 0.0), and the derived figures (progress, rates, ETA) computed
// once, here.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "tessera/error_estimator.h"
#include "tessera/v1/client.pb.h"

namespace tessera::farm {

// What a job's record implies about its progress. `render_seconds` of the record is the
// time since the job started (first lease) — the coordinator's clock, so a client that
// starts watching mid-job sees the same rate as one that watched from the start.
struct JobProgress {
    double fraction = 0;  // 0..1; 1 once done
    std::optional<double> unitsPerSecond, sppPerSecond;
    std::optional<double> etaSeconds;  // running jobs with a rate; 0 once done
    // A target-error job ends at its target, usually before its units (the spp cap) run
    // out: its fraction and ETA come from the error (which falls as 1/t), capped by the
    // units left.
    bool byError = false;
};
JobProgress jobProgress(const v1::JobInfo& j);

// "running", "drained", ...: stopped, offline, disabled, draining/drained, busy or idle.
std::string workerStateName(const v1::WorkerInfo& w);
// "active", "drain", "disabled".
std::string workerModeName(v1::WorkerMode m);
// "pending", "leased", "merging", "done", "unscheduled".
std::string unitStateName(v1::UnitState s);

// A job's error estimate reliability as the protocol carries it, from the estimator's.
v1::EstimateReliability toProto(ErrorEstimator::Reliability r);
// What a user reads beside the estimate: "" when it is reliable, else why not.
std::string estimateNote(v1::EstimateReliability r);

nlohmann::json jobJson(const v1::JobInfo& j);
// `nowUnix`: for seconds_since_heartbeat.
nlohmann::json workerJson(const v1::WorkerInfo& w, double nowUnix);
nlohmann::json unitJson(const v1::UnitInfo& u);
// A progress event of `tessera watch --json`; `job` is the job as of this event (its
// counters updated from it), for the rate and ETA.
nlohmann::json eventJson(const v1::WatchJobReply& e, const v1::JobInfo& job);

}  // namespace tessera::farm
