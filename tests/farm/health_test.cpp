// The coordinator's server answers the standard gRPC health check, for the whole server and
// for each of its two services, and really serves both services on the bound port.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "coordinator.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "services.h"

using namespace tessera;

TEST(Health, CoordinatorServesHealthAndBothServices) {
    std::filesystem::remove_all("health-test");
    coord::CoordinatorOptions o;
    o.stateDir = "health-test";
    coord::Coordinator c(o, std::make_unique<coord::MemoryStateStore>());
    auto server = coord::startServer(c, "127.0.0.1:0");
    ASSERT_GT(server->port, 0);
    auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(server->port),
                                  grpc::InsecureChannelCredentials());
    auto health = grpc::health::v1::Health::NewStub(ch);
    for (std::string svc : {"", "tessera.v1.ClientService", "tessera.v1.WorkerService"}) {
        grpc::ClientContext ctx;
        grpc::health::v1::HealthCheckRequest req;
        req.set_service(svc);
        grpc::health::v1::HealthCheckResponse rep;
        grpc::Status s = health->Check(&ctx, req, &rep);
        ASSERT_TRUE(s.ok()) << svc << ": " << s.error_message();
        EXPECT_EQ(rep.status(), grpc::health::v1::HealthCheckResponse::SERVING) << svc;
    }
    {
        grpc::ClientContext ctx;
        grpc::health::v1::HealthCheckRequest req;
        req.set_service("no.such.Service");
        grpc::health::v1::HealthCheckResponse rep;
        EXPECT_EQ(health->Check(&ctx, req, &rep).error_code(), grpc::StatusCode::NOT_FOUND);
    }
    auto client = v1::ClientService::NewStub(ch);
    grpc::ClientContext ctx;
    v1::ListJobsReply jobs;
    EXPECT_TRUE(client->ListJobs(&ctx, {}, &jobs).ok());
    auto worker = v1::WorkerService::NewStub(ch);
    grpc::ClientContext ctx2;
    v1::RegisterWorkerRequest rr;
    rr.set_name("probe");
    v1::RegisterWorkerReply wr;
    EXPECT_TRUE(worker->RegisterWorker(&ctx2, rr, &wr).ok());
    EXPECT_FALSE(wr.worker_id().empty());
    server->server->Shutdown();
}
