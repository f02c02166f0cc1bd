// The worker's loop: register, long-poll for units, render, return tiles; heartbeats on the
// side; reconnects with backoff when the coordinator is away.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include "metrics.h"
#include "tessera/farm/blob_dir.h"
#include "tessera/farm/common.h"
#include "tessera/farm/security.h"
#include "tessera/v1/worker.grpc.pb.h"
#include "tessera/weighted_tile.h"

namespace tessera {
class Scene;
}

namespace tessera::workersvc {

struct WorkerOptions {
    std::string coordinator;
    std::string name;
    int threads = 0;  // 0: all cores
    std::filesystem::path cacheDir;
    uint64_t cacheLimitBytes = uint64_t(4) << 30;
    std::chrono::milliseconds pollWait{5000};
    // Sleeps this long before rendering each unit: lets tests catch a worker mid-lease.
    std::chrono::milliseconds unitDelay{0};
    size_t maxScenes = 2;            // scenes kept loaded (one per job)
    bool compactBvh = false;         // less memory per scene, slower tracing (BvhLayout)
    farm::ChannelSecurity security;  // worker token, TLS
};

class Worker {
public:
    explicit Worker(WorkerOptions opts);
    ~Worker();
    // Runs until stop(); returns the process exit code.
    int run();
    // Asks the loop to finish the current unit (if any) and return. Safe from any thread.
    void stop();
    const WorkerMetrics& metrics() const { return metrics_; }

private:
    bool registerWithBackoff();
    // Tells the coordinator this worker is gone (at the end of run()).
    void deregister();
    void heartbeatLoop();
    void process(const v1::LeaseWorkReply& lease);
    // Loads the unit's scene unless it is the one already loaded; throws with a message.
    void prepareScene(const v1::WorkUnit& unit);
    void fetchBlob(const Digest& d);
    void evictCache(const std::set<std::string>& keep);
    bool sleepUnlessStopped(std::chrono::milliseconds d);
    void sendCompletion(v1::CompleteWorkRequest& req, const std::string& jobId, uint32_t unit);
    // Hands a finished unit's result to the sender thread (waits while more than
    // kOutboxDepth results are unacknowledged), so that the next unit is leased and rendered while
    // the coordinator merges this one and makes it durable.
    void post(v1::CompleteWorkRequest req, const v1::WorkUnit& unit,
              std::unique_ptr<WeightedTile> tile);
    void senderLoop();

    WorkerOptions opts_;
    bool refused_ = false;  // the coordinator rejected our token: exit non-zero
    std::shared_ptr<grpc::Channel> channel_;
    std::unique_ptr<v1::WorkerService::Stub> stub_;
    farm::BlobDir blobs_;

    std::mutex mu_;
    std::condition_variable cv_, hbCv_;
    std::atomic<bool> stop_{false};
    std::string workerId_;
    std::string currentLease_;
    bool currentRevoked_ = false;
    bool sending_ = false;  // the result is on its way: the lease ends any moment

    // Results rendered but not yet acknowledged, oldest first. Their leases stay in the
    // heartbeat until the coordinator has them, so none expires while waiting its turn.
    struct Outgoing {
        v1::CompleteWorkRequest req;
        // Encoded into req by the sender: EXR compression is serial work that would
        // otherwise leave the render threads idle between units.
        std::unique_ptr<WeightedTile> tile;
        std::string jobId;
        uint32_t unit = 0;
        // The heartbeat reads this under the lock while the sender fills req without it.
        std::string leaseId;
    };
    static constexpr size_t kOutboxDepth = 1;
    std::deque<Outgoing> outbox_;
    bool senderStop_ = false;  // run() has drained the outbox: the sender may return
    std::condition_variable outCv_;
    std::chrono::milliseconds heartbeatInterval_{3000};
    grpc::ClientContext* pollCtx_ = nullptr;

    // Loaded scenes by job, most recently used last: two jobs of equal priority share a
    // worker unit by unit, and each must not be reloaded at every switch.
    struct LoadedScene {
        std::string job;
        std::shared_ptr<Scene> scene;
    };
    std::vector<LoadedScene> scenes_;
    std::shared_ptr<Scene> scene_;  // the current unit's
    uint64_t fetchedBlobs_ = 0, fetchedBytes_ = 0, cachedBlobs_ = 0;
    WorkerMetrics metrics_;
};

}  // namespace tessera::workersvc
