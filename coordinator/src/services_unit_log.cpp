// GetUnitLog: what the workers logged while rendering a unit (unit_logs.h). A read call: any
// client may make it.
#include <fmt/format.h>

#include "coordinator.h"
#include "services.h"

namespace tessera::coord {

using grpc::Status;
using grpc::StatusCode;

Status Coordinator::unitLog(const std::string& id, uint32_t unit, v1::GetUnitLogReply* out) {
    {
        std::lock_guard<std::mutex> g(s_.mu);
        const Job* j = s_.jobs.find(id);
        if (!j) return unknownJob(id);
        // A path_guided job's training units are numbered apart (guide_training.h).
        const bool training = j->rec.spec.has_guide() && GuideTraining::isTrainingUnit(unit);
        if (!training && unit >= j->units.size())
            return Status(StatusCode::OUT_OF_RANGE, fmt::format("job {} has units 0 to {}, not {}",
                                                                id, j->units.size() - 1, unit));
    }
    // Read without the farm's lock: the file may be long, and the store has a lock of its own.
    for (UnitLogEntry& e : merger_.unitLogs().read(id, unit)) {
        v1::UnitLogAttempt* a = out->add_attempts();
        a->set_attempt(e.attempt);
        a->set_worker(std::move(e.worker));
        a->set_failed(e.failed);
        a->set_time_unix(e.timeUnix);
        a->set_text(std::move(e.text));
        a->set_cut(e.cut);
    }
    return Status::OK;
}

Status ClientServiceImpl::GetUnitLog(grpc::ServerContext* ctx, const v1::GetUnitLogRequest* req,
                                     v1::GetUnitLogReply* out) {
    return guardedCall("GetUnitLog", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        return c_.unitLog(req->job_id(), req->unit(), out);
    });
}

}  // namespace tessera::coord
