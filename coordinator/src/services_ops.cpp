// The gRPC faces of job and worker control (operations.cpp has the logic).
#include "services.h"

namespace tessera::coord {

using grpc::ServerContext;
using grpc::Status;

Status ClientServiceImpl::SetJobPriority(ServerContext* ctx, const v1::SetJobPriorityRequest* req,
                                         v1::SetJobPriorityReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    return c_.setPriority(req->job_id(), req->priority(), out->mutable_job());
}

Status ClientServiceImpl::RetryJob(ServerContext* ctx, const v1::RetryJobRequest* req,
                                   v1::RetryJobReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    return c_.retry(req->job_id(), out->mutable_job());
}

Status ClientServiceImpl::DeleteJob(ServerContext* ctx, const v1::DeleteJobRequest* req,
                                    v1::DeleteJobReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    v1::JobState before = v1::JOB_STATE_UNSPECIFIED;
    Status s = c_.remove(req->job_id(), &before);
    out->set_state(before);
    return s;
}

Status ClientServiceImpl::ListUnits(ServerContext* ctx, const v1::ListUnitsRequest* req,
                                    v1::ListUnitsReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    return c_.units(*req, out);
}

Status ClientServiceImpl::SetWorkerMode(ServerContext* ctx, const v1::SetWorkerModeRequest* req,
                                        v1::SetWorkerModeReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    std::vector<v1::WorkerInfo> ws;
    Status s = c_.setWorkerMode(req->worker(), req->mode(), &ws);
    for (auto& w : ws) *out->add_workers() = std::move(w);
    return s;
}

Status ClientServiceImpl::ClearBlocklist(ServerContext* ctx, const v1::ClearBlocklistRequest* req,
                                         v1::ClearBlocklistReply* out) {
    if (Status a = auth_.check(ctx, Role::Client); !a.ok()) return a;
    std::vector<std::string> jobs;
    Status s = c_.clearBlocklist(req->worker(), req->job_id(), &jobs);
    for (auto& j : jobs) out->add_job_ids(j);
    return s;
}

Status WorkerServiceImpl::DeregisterWorker(ServerContext* ctx,
                                           const v1::DeregisterWorkerRequest* req,
                                           v1::DeregisterWorkerReply*) {
    if (Status a = auth_.check(ctx, Role::Worker); !a.ok()) return a;
    return c_.deregisterWorker(req->worker_id());
}

}  // namespace tessera::coord
