// The gRPC faces of job and worker control (operations.cpp has the logic).
#include <fmt/format.h>

#include "services.h"

namespace tessera::coord {

using grpc::ServerContext;
using grpc::Status;
using grpc::StatusCode;

Status ClientServiceImpl::SetJobPriority(ServerContext* ctx, const v1::SetJobPriorityRequest* req,
                                         v1::SetJobPriorityReply* out) {
    return guardedCall("SetJobPriority", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        std::string owner;
        if (Status o = mayChange(ctx, req->job_id(), &owner); !o.ok()) return o;
        Status s = c_.setPriority(req->job_id(), req->priority(), out->mutable_job());
        out->mutable_job()->set_owner(owner);
        return s;
    });
}

Status ClientServiceImpl::RetryJob(ServerContext* ctx, const v1::RetryJobRequest* req,
                                   v1::RetryJobReply* out) {
    return guardedCall("RetryJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        std::string owner;
        if (Status o = mayChange(ctx, req->job_id(), &owner); !o.ok()) return o;
        Status s = c_.retry(req->job_id(), out->mutable_job());
        out->mutable_job()->set_owner(owner);
        return s;
    });
}

Status ClientServiceImpl::PauseJob(ServerContext* ctx, const v1::PauseJobRequest* req,
                                   v1::PauseJobReply* out) {
    return guardedCall("PauseJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        std::string owner;
        if (Status o = mayChange(ctx, req->job_id(), &owner); !o.ok()) return o;
        Status s = c_.pause(req->job_id(), out->mutable_job());
        out->mutable_job()->set_owner(owner);
        return s;
    });
}

Status ClientServiceImpl::ResumeJob(ServerContext* ctx, const v1::ResumeJobRequest* req,
                                    v1::ResumeJobReply* out) {
    return guardedCall("ResumeJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        std::string owner;
        if (Status o = mayChange(ctx, req->job_id(), &owner); !o.ok()) return o;
        Status s = c_.resume(req->job_id(), out->mutable_job());
        out->mutable_job()->set_owner(owner);
        return s;
    });
}

Status ClientServiceImpl::ExtendJob(ServerContext* ctx, const v1::ExtendJobRequest* req,
                                    v1::ExtendJobReply* out) {
    return guardedCall("ExtendJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (req->spp() == 0 && req->target_error() == 0)
            return Status(StatusCode::INVALID_ARGUMENT,
                          "say what to extend the job to: its new spp, or a target-error job's "
                          "lower target error");
        std::string owner;
        if (Status o = mayChange(ctx, req->job_id(), &owner); !o.ok()) return o;
        Status s = c_.extend(req->job_id(), req->spp(), req->target_error(), out->mutable_job());
        out->mutable_job()->set_owner(owner);
        return s;
    });
}

Status ClientServiceImpl::DeleteJob(ServerContext* ctx, const v1::DeleteJobRequest* req,
                                    v1::DeleteJobReply* out) {
    return guardedCall("DeleteJob", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (Status o = mayChange(ctx, req->job_id()); !o.ok()) return o;
        v1::JobState before = v1::JOB_STATE_UNSPECIFIED;
        Status s = c_.remove(req->job_id(), &before);
        out->set_state(before);
        return s;
    });
}

Status ClientServiceImpl::ListUnits(ServerContext* ctx, const v1::ListUnitsRequest* req,
                                    v1::ListUnitsReply* out) {
    return guardedCall("ListUnits", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        return c_.units(*req, out);
    });
}

Status ClientServiceImpl::SetWorkerMode(ServerContext* ctx, const v1::SetWorkerModeRequest* req,
                                        v1::SetWorkerModeReply* out) {
    return guardedCall("SetWorkerMode", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        if (!v1::WorkerMode_IsValid(req->mode()))
            return Status(StatusCode::INVALID_ARGUMENT,
                          fmt::format("mode {} is not a worker mode (0: active, 1: drain, 2: "
                                      "disabled)",
                                      int(req->mode())));
        std::vector<v1::WorkerInfo> ws;
        Status s = c_.setWorkerMode(req->worker(), req->mode(), &ws);
        for (auto& w : ws) *out->add_workers() = std::move(w);
        return s;
    });
}

Status ClientServiceImpl::ClearBlocklist(ServerContext* ctx, const v1::ClearBlocklistRequest* req,
                                         v1::ClearBlocklistReply* out) {
    return guardedCall("ClearBlocklist", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
        // Naming a job changes that job's scheduling: its owner's call. Without one it is a
        // worker's control, as its mode is.
        if (!req->job_id().empty())
            if (Status o = mayChange(ctx, req->job_id()); !o.ok()) return o;
        std::vector<std::string> jobs;
        Status s = c_.clearBlocklist(req->worker(), req->job_id(), &jobs);
        for (auto& j : jobs) out->add_job_ids(j);
        return s;
    });
}

Status WorkerServiceImpl::DeregisterWorker(ServerContext* ctx,
                                           const v1::DeregisterWorkerRequest* req,
                                           v1::DeregisterWorkerReply*) {
    return guardedCall("DeregisterWorker", [&]() -> Status {
        if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
        return c_.deregisterWorker(req->worker_id());
    });
}

}  // namespace tessera::coord
