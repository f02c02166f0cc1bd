// The JSON shape the CLI and /api/ share (farm/src/json.cpp): progress, rate and ETA from a
// job's own render time, null for what is not known, worker states.
#include "tessera/farm/json.h"

#include <gtest/gtest.h>

using namespace tessera;

namespace {

v1::JobInfo running(uint32_t done, uint32_t total, double seconds) {
    v1::JobInfo j;
    j.set_job_id("job-1");
    j.set_state(v1::JOB_STATE_RUNNING);
    j.set_width(10);
    j.set_height(10);
    j.set_units_done(done);
    j.set_units_total(total);
    j.set_render_seconds(seconds);
    j.set_samples_total(uint64_t(done) * 100);
    j.set_submitted_unix(1000);
    j.set_started_unix(1001);
    j.set_error_estimate(-1);
    return j;
}

TEST(FarmJson, UniformJobRateAndEtaFromItsOwnStart) {
    farm::JobProgress p = farm::jobProgress(running(25, 100, 10));
    EXPECT_DOUBLE_EQ(p.fraction, 0.25);
    ASSERT_TRUE(p.unitsPerSecond && p.etaSeconds);
    EXPECT_DOUBLE_EQ(*p.unitsPerSecond, 2.5);
    EXPECT_DOUBLE_EQ(*p.etaSeconds, 30.0);
    // Nothing merged yet: no rate, no ETA (never a division by a tiny time).
    p = farm::jobProgress(running(0, 100, 0.001));
    EXPECT_FALSE(p.unitsPerSecond);
    EXPECT_FALSE(p.etaSeconds);
}

TEST(FarmJson, FinishedJobIsWholeWithItsFinalRate) {
    v1::JobInfo j = running(64, 64, 4);
    j.set_state(v1::JOB_STATE_DONE);
    j.set_finished_unix(1005);
    farm::JobProgress p = farm::jobProgress(j);
    EXPECT_EQ(p.fraction, 1.0);
    EXPECT_EQ(*p.etaSeconds, 0.0);
    EXPECT_DOUBLE_EQ(*p.unitsPerSecond, 16.0);
}

TEST(FarmJson, TargetErrorJobFollowsItsErrorCappedByTheUnitsLeft) {
    v1::JobInfo j = running(40, 400, 10);
    j.set_target_error(1e-3);
    j.set_error_estimate(2e-3);
    farm::JobProgress p = farm::jobProgress(j);
    // err ∝ 1/t: half the error still to lose is as long again as so far.
    EXPECT_TRUE(p.byError);
    EXPECT_DOUBLE_EQ(p.fraction, 0.5);
    EXPECT_DOUBLE_EQ(*p.etaSeconds, 10.0);
    // A target far below what the spp cap reaches: the units left bound the ETA.
    j.set_error_estimate(1.0);
    p = farm::jobProgress(j);
    EXPECT_DOUBLE_EQ(*p.etaSeconds, 360.0 / 4.0);
    // Done before its units ran out: whole.
    j.set_state(v1::JOB_STATE_DONE);
    EXPECT_EQ(farm::jobProgress(j).fraction, 1.0);
}

TEST(FarmJson, UnknownValuesAreNull) {
    v1::JobInfo j;
    j.set_job_id("job-2");
    j.set_state(v1::JOB_STATE_QUEUED);
    j.set_submitted_unix(1000);
    j.set_error_estimate(-1);
    nlohmann::json o = farm::jobJson(j);
    for (const char* k :
         {"started_unix", "finished_unix", "render_seconds", "eta_seconds", "units_per_second",
          "spp_per_second", "error_estimate", "target_error", "error", "integrator"})
        EXPECT_TRUE(o.at(k).is_null()) << k << " = " << o.at(k);
    EXPECT_EQ(o.at("id"), "job-2");
    EXPECT_EQ(o.at("state"), "queued");
    EXPECT_EQ(o.at("submitted_unix"), 1000.0);
    o = farm::jobJson(running(10, 100, 5));
    EXPECT_TRUE(o.at("finished_unix").is_null());
    EXPECT_EQ(o.at("started_unix"), 1001.0);
}

TEST(FarmJson, WorkerStates) {
    v1::WorkerInfo w;
    w.set_worker_id("w-1");
    w.set_online(true);
    EXPECT_EQ(farm::workerStateName(w), "idle");
    w.set_leases(1);
    w.add_job_ids("job-1");
    EXPECT_EQ(farm::workerStateName(w), "busy");
    w.set_mode(v1::WORKER_MODE_DRAIN);
    EXPECT_EQ(farm::workerStateName(w), "draining");
    w.set_leases(0);
    EXPECT_EQ(farm::workerStateName(w), "drained");
    w.set_mode(v1::WORKER_MODE_DISABLED);
    EXPECT_EQ(farm::workerStateName(w), "disabled");
    w.set_online(false);
    EXPECT_EQ(farm::workerStateName(w), "offline");
    w.set_stopped(true);
    EXPECT_EQ(farm::workerStateName(w), "stopped");
    nlohmann::json o = farm::workerJson(w, 50);
    EXPECT_EQ(o.at("jobs"), nlohmann::json::array({"job-1"}));
    EXPECT_TRUE(o.at("last_heartbeat_unix").is_null());
    EXPECT_EQ(o.at("mode"), "disabled");
}

}  // namespace
