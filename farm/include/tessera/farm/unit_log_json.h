// A unit's log as JSON, the same for `tessera units JOB --log UNIT --json` and
// GET /api/jobs/ID/units/U/log.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "tessera/v1/client.pb.h"

namespace tessera::farm {

inline nlohmann::json unitLogJson(const std::string& jobId, uint32_t unit,
                                  const v1::GetUnitLogReply& r) {
    nlohmann::json attempts = nlohmann::json::array();
    for (const v1::UnitLogAttempt& a : r.attempts())
        attempts.push_back({{"attempt", a.attempt()},
                            {"worker", a.worker()},
                            {"failed", a.failed()},
                            {"time_unix", a.time_unix()},
                            {"cut", a.cut()},
                            {"text", a.text()}});
    return {{"job_id", jobId}, {"unit", unit}, {"attempts", attempts}};
}

}  // namespace tessera::farm
