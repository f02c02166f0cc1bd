// The gRPC faces of the coordinator: the client service, the worker service, and a server
// that hosts both plus the standard health service.
#pragma once

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <string>

#include "auth.h"
#include "coordinator.h"
#include "tessera/v1/client.grpc.pb.h"
#include "tessera/v1/worker.grpc.pb.h"

namespace tessera::coord {

class ClientServiceImpl final : public v1::ClientService::Service {
public:
    ClientServiceImpl(Coordinator& c, const Authenticator& auth) : c_(c), auth_(auth) {}
    grpc::Status FindMissingBlobs(grpc::ServerContext*, const v1::FindMissingBlobsRequest*,
                                  v1::FindMissingBlobsReply*) override;
    grpc::Status UploadBlobs(grpc::ServerContext*, grpc::ServerReader<v1::UploadBlobsRequest>*,
                             v1::UploadBlobsReply*) override;
    grpc::Status SubmitJob(grpc::ServerContext*, const v1::SubmitJobRequest*,
                           v1::SubmitJobReply*) override;
    grpc::Status GetJob(grpc::ServerContext*, const v1::GetJobRequest*, v1::GetJobReply*) override;
    grpc::Status ListJobs(grpc::ServerContext*, const v1::ListJobsRequest*,
                          v1::ListJobsReply*) override;
    grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest*,
                          grpc::ServerWriter<v1::WatchJobReply>*) override;
    grpc::Status CancelJob(grpc::ServerContext*, const v1::CancelJobRequest*,
                           v1::CancelJobReply*) override;
    grpc::Status FetchResult(grpc::ServerContext*, const v1::FetchResultRequest*,
                             grpc::ServerWriter<v1::FetchResultReply>*) override;
    grpc::Status ListWorkers(grpc::ServerContext*, const v1::ListWorkersRequest*,
                             v1::ListWorkersReply*) override;
    // Job and worker control (services_ops.cpp).
    grpc::Status SetJobPriority(grpc::ServerContext*, const v1::SetJobPriorityRequest*,
                                v1::SetJobPriorityReply*) override;
    grpc::Status RetryJob(grpc::ServerContext*, const v1::RetryJobRequest*,
                          v1::RetryJobReply*) override;
    grpc::Status DeleteJob(grpc::ServerContext*, const v1::DeleteJobRequest*,
                           v1::DeleteJobReply*) override;
    grpc::Status ListUnits(grpc::ServerContext*, const v1::ListUnitsRequest*,
                           v1::ListUnitsReply*) override;
    grpc::Status PauseJob(grpc::ServerContext*, const v1::PauseJobRequest*,
                          v1::PauseJobReply*) override;
    grpc::Status ResumeJob(grpc::ServerContext*, const v1::ResumeJobRequest*,
                           v1::ResumeJobReply*) override;
    grpc::Status ExtendJob(grpc::ServerContext*, const v1::ExtendJobRequest*,
                           v1::ExtendJobReply*) override;
    grpc::Status SetWorkerMode(grpc::ServerContext*, const v1::SetWorkerModeRequest*,
                               v1::SetWorkerModeReply*) override;
    grpc::Status ClearBlocklist(grpc::ServerContext*, const v1::ClearBlocklistRequest*,
                                v1::ClearBlocklistReply*) override;
    grpc::Status GetConvergenceLog(grpc::ServerContext*, const v1::GetConvergenceLogRequest*,
                                   v1::GetConvergenceLogReply*) override;
    // services_unit_log.cpp
    grpc::Status GetUnitLog(grpc::ServerContext*, const v1::GetUnitLogRequest*,
                            v1::GetUnitLogReply*) override;

private:
    // OK when the caller may change job `id`: its owner, or an admin token. *owner receives
    // who that is. An unknown job passes, for the call itself to say so.
    grpc::Status mayChange(const grpc::ServerContext* ctx, const std::string& id,
                           std::string* owner = nullptr);

    Coordinator& c_;
    const Authenticator& auth_;
};

class WorkerServiceImpl final : public v1::WorkerService::Service {
public:
    WorkerServiceImpl(Coordinator& c, const Authenticator& auth) : c_(c), auth_(auth) {}
    grpc::Status RegisterWorker(grpc::ServerContext*, const v1::RegisterWorkerRequest*,
                                v1::RegisterWorkerReply*) override;
    grpc::Status LeaseWork(grpc::ServerContext*, const v1::LeaseWorkRequest*,
                           v1::LeaseWorkReply*) override;
    grpc::Status Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest*,
                           v1::HeartbeatReply*) override;
    grpc::Status CompleteWork(grpc::ServerContext*, const v1::CompleteWorkRequest*,
                              v1::CompleteWorkReply*) override;
    grpc::Status FetchBlob(grpc::ServerContext*, const v1::FetchBlobRequest*,
                           grpc::ServerWriter<v1::FetchBlobReply>*) override;
    grpc::Status DeregisterWorker(grpc::ServerContext*, const v1::DeregisterWorkerRequest*,
                                  v1::DeregisterWorkerReply*) override;

private:
    Coordinator& c_;
    const Authenticator& auth_;
};

// Both services and health on `listen`; *port receives the bound port (for ":0").
struct CoordinatorServer {
    std::unique_ptr<ClientServiceImpl> client;
    std::unique_ptr<WorkerServiceImpl> worker;
    std::unique_ptr<grpc::Server> server;
    int port = 0;
};
// `auth` must outlive the server.
std::unique_ptr<CoordinatorServer> startServer(Coordinator& c, const std::string& listen,
                                               const Authenticator& auth = Authenticator::off(),
                                               const ServerTls& tls = {});

inline constexpr size_t kChunkBytes = 1 << 20;

// A status the coordinator answers with carries its code and message again in its details
// (a serialized google.rpc.Status): a client can tell such an answer, e.g. UNAVAILABLE while
// the state folder cannot be written, from gRPC's own status for a channel that failed,
// which has the same code but no details.
grpc::Status answered(const grpc::Status& s);

// Whatever throws in a call becomes its error, logged with the call's name, never gRPC's
// bare "Unexpected error in RPC handling"; the status is answered().
grpc::Status guardedCall(const char* rpc, const std::function<grpc::Status()>& f);

// OK for a ListJobs page token: empty (the first page) or what next_page_token gave.
grpc::Status checkPageToken(const std::string& token);

}  // namespace tessera::coord
