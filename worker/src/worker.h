// The worker's loops: register, lease units (long poll, or in the reply to the previous
// result), render one unit per render thread, return tiles from a sender thread; heartbeats on
// the side; reconnects with backoff when the coordinator is away.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "metrics.h"
#include "tessera/error.h"
#include "tessera/farm/blob_dir.h"
#include "tessera/farm/common.h"
#include "tessera/farm/security.h"
#include "tessera/v1/worker.grpc.pb.h"
#include "tessera/weighted_tile.h"

namespace tessera {
class Scene;
class Trainable;
class TrainedState;
class ThreadTraining;
class UnitStatistics;
}  // namespace tessera

namespace tessera::workersvc {

// A failure of the connection rather than of the unit: not worth an attempt of the unit's
// retry budget. The lease is left to expire and the unit goes back to the queue.
class TransientError : public Error {
public:
    using Error::Error;
};

// A gRPC deadline `d` from now.
inline std::chrono::system_clock::time_point after(std::chrono::milliseconds d) {
    return std::chrono::system_clock::now() + d;
}

// A unit of a path_guided job as the worker renders it (worker_guide.cpp); empty for other
// integrators.
struct GuidedUnit {
    const Trainable* trainable = nullptr;
    std::shared_ptr<const TrainedState> state;  // the guide it renders with
    std::unique_ptr<UnitStatistics> stats;      // a training unit's
    bool training = false;
    // The seed its samples come from: a training unit's are the training seed's.
    uint64_t seed(uint64_t imageSeed) const;
    // Its guide and statistics bound to the calling thread while the result lives.
    std::unique_ptr<ThreadTraining> bind() const;
};

class UnitLog;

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
    std::vector<std::string> tags;   // pools it serves (--tags), sent at registration
    std::string embreeIsa;           // forced Embree code path (--embree-isa); empty: Embree's
};

class Worker {
public:
    explicit Worker(WorkerOptions opts);
    ~Worker();
    // Runs until stop(); returns the process exit code.
    int run();
    // Asks the loop to finish the units being rendered (if any) and return; units leased but
    // not started go back to the queue when it deregisters. Safe from any thread.
    void stop();
    const WorkerMetrics& metrics() const { return metrics_; }

private:
    // A leased unit that no render thread has started yet.
    struct Held {
        std::string leaseId;
        v1::WorkUnit unit;
        uint64_t reply = 0;  // which reply brought it (replies_ then)
    };

    bool registerWithBackoff();
    // Tells the coordinator this worker is gone (at the end of run()).
    void deregister();
    void heartbeatLoop();
    // One per render thread: takes the next leased unit, renders it on this thread alone
    // (no fork-join over the tile: a worker with T threads renders T units at once), hands
    // the result to the sender.
    void renderLoop();
    void renderUnit(const Held& h);
    // The unit's result into `req`: a training unit's statistics, else its tile encoded.
    void packResult(const GuidedUnit& guided, const v1::WorkUnit& u, const WeightedTile& out,
                    double renderSeconds, UnitLog& log, v1::CompleteWorkRequest& req);
    // The unit's scene, loaded unless it is one already loaded; throws with a message.
    // One render thread loads while the others wait for it.
    std::shared_ptr<Scene> prepareScene(const v1::WorkUnit& unit);
    // prepareScene's steps, with sceneMu_ held: the job's scene if it is loaded (now the
    // most recent); unloading the oldest scenes beyond maxScenes; the job's files fetched
    // or taken from the cache and laid out under its folder (their digests into `keep`);
    // the scene loaded from there, errors naming files as the client knows them.
    std::shared_ptr<Scene> reuseScene(const std::string& job);
    void makeRoomForScene();
    std::filesystem::path sceneFiles(const v1::WorkUnit& unit, std::set<std::string>& keep);
    std::shared_ptr<Scene> loadJobScene(const v1::WorkUnit& unit, const std::filesystem::path& dir);
    void fetchBlob(const Digest& d);
    // The guide of a path_guided job's unit (worker_guide.cpp); throws with a message when
    // the unit and the scene's integrator disagree on training.
    GuidedUnit prepareGuide(const v1::WorkUnit& unit, const Scene& scene);
    std::shared_ptr<const TrainedState> guideState(const v1::WorkUnit& unit, const Trainable& t);
    void evictCache(const std::set<std::string>& keep);
    bool sleepUnlessStopped(std::chrono::milliseconds d);
    // What became of a result sent: taken (merged, dropped or a failure recorded), unknown to
    // the coordinator (NOT_FOUND: it restarted or forgot the lease), or lost (refused, or
    // not delivered after the retries).
    enum class Fate { Taken, NotTaken, Lost };
    // Sends the request's results (its own and more_results), retrying transient errors;
    // the fate of each, in order.
    std::vector<Fate> sendCompletion(const v1::CompleteWorkRequest& req,
                                     v1::CompleteWorkReply* rep);
    // Hands a finished unit's result to the sender thread (waits while more than one result
    // per render thread is unacknowledged), so that the render threads go on with the next
    // units while the coordinator merges this one and makes it durable.
    void post(v1::CompleteWorkRequest req, const Held& h);
    void senderLoop();

    // Under mu_. Units leased and not yet sent: queued and being rendered.
    size_t held() const { return ready_.size() + rendering_.size(); }
    // Whether recent units rendered in under kFastUnitSeconds.
    bool fast() const;
    // How many units to hold: one per render thread, and when units render fast as many
    // again (a call's round trip would otherwise idle a thread after every unit) plus those
    // rendered while results wait to be sent together.
    size_t target() const;
    // Results one CompleteWork carries: several for fast units, if the coordinator takes them.
    size_t batchSize() const;
    // Units to ask for now: up to the target, less those already asked for.
    uint32_t wanted() const;
    // Whether the lease loop asks, rather than leaving it to the next result's reply:
    // when no result is on its way, or a render thread has nothing to do.
    bool leaseLoopAsks() const;
    // Queues the units of a LeaseWork reply or of a CompleteWork reply's `next`.
    void take(const v1::LeaseWorkReply& rep);
    // The queued units' leases are of a coordinator that no longer knows them (it restarted
    // or forgot this worker): rendering them would be wasted.
    void dropQueued(const char* why);

    WorkerOptions opts_;
    std::string host_;  // for the units' logs
    int threads_ = 1;
    bool refused_ = false;  // the coordinator rejected our token: exit non-zero
    std::shared_ptr<grpc::Channel> channel_;
    std::unique_ptr<v1::WorkerService::Stub> stub_;
    farm::BlobDir blobs_;

    std::mutex mu_;
    // cv_: stop; workCv_: units queued (render threads); fetchCv_: the lease loop's
    // condition changed; hbCv_: the heartbeat; outCv_: the outbox.
    std::condition_variable cv_, workCv_, fetchCv_, hbCv_;
    std::atomic<bool> stop_{false};
    std::string workerId_;
    std::deque<Held> ready_;
    std::map<std::string, std::string> rendering_;  // lease -> job of the units being rendered
    // Jobs whose last unit here failed: one unit of each at a time until one renders, so
    // that a scene that does not load fails one unit's attempts, not one of every thread's.
    std::set<std::string> probation_;
    // Whether a render thread may start `h` now (not while its job is on probation and a
    // unit of it renders).
    bool startable(const Held& h) const;
    std::set<std::string> revokedSeen_;  // revoked while rendering: logged once
    uint32_t asking_ = 0;                // units asked for by calls in flight
    int idle_ = 0;                       // render threads waiting for a unit
    double recentUnitSeconds_ = -1;      // a decayed mean of units' render times; -1: none yet
    uint64_t replies_ = 0;               // replies that brought units
    // Per job, the reply count when this worker's last failure of it was acknowledged
    // (UINT64_MAX while one is on its way). A unit of the job leased before that which
    // fails too is given back instead of counted: the coordinator hears of one failure
    // before it decides what this worker gets next, as with one unit at a time.
    std::map<std::string, uint64_t> failureAcked_;
    std::vector<std::string> toRelease_;  // given back with the next result

    // Results rendered but not yet acknowledged, oldest first. Their leases stay in the
    // heartbeat until the coordinator has them, so none expires while waiting its turn.
    struct Outgoing {
        v1::CompleteWorkRequest req;
        std::string jobId;
        // The heartbeat reads this under the lock while the sender fills req without it.
        std::string leaseId;
        bool failed = false;  // an error, not a tile: sent at once
        std::chrono::steady_clock::time_point queued{};
        bool sending = false;  // a sender has it
    };
    // Whether the unsent results, `oldest` first, go now: a batch is full, the oldest waited
    // long enough or is a failure, the worker holds no unit that could join them, or it stops.
    bool batchDue(const Outgoing& oldest, size_t unsent) const;
    // A list: senders take any unsent result and remove it when answered.
    std::list<Outgoing> outbox_;
    // Results sent at once: one per render thread (at most 4), so that a result waiting for
    // the coordinator's journal sync does not hold up the next (the coordinator's group
    // commit covers the results that arrive during one sync with the next). One thread:
    // one at a time, so results arrive in the order units were leased.
    int senders_ = 1;
    bool senderStop_ = false;  // run() has drained the outbox: the sender may return
    std::condition_variable outCv_;
    std::chrono::milliseconds heartbeatInterval_{3000};
    uint32_t maxResults_ = 1;     // per CompleteWork, as the coordinator announced
    bool beatInResults_ = false;  // results may carry the heartbeat (the coordinator said so)
    // When the last heartbeat that the coordinator answered was sent (on its own or with
    // results); the next is due one interval later.
    std::chrono::steady_clock::time_point lastBeat_{};
    // The heartbeat of every lease the worker holds but those in `except`. Under mu_.
    v1::HeartbeatRequest beat(const std::set<std::string>& except) const;
    // Drops the queued units whose leases `rep` revokes. Under mu_.
    void revoked(const v1::HeartbeatReply& rep);
    grpc::ClientContext* pollCtx_ = nullptr;

    // Loaded scenes by job, most recently used last: two jobs of equal priority share a
    // worker unit by unit, and each must not be reloaded at every switch. Under sceneMu_.
    struct LoadedScene {
        std::string job;
        std::shared_ptr<Scene> scene;
    };
    std::mutex sceneMu_;
    std::vector<LoadedScene> scenes_;
    // Guides loaded, by job and digest, most recently used last. Under guideMu_.
    std::mutex guideMu_;
    std::list<std::pair<std::string, std::shared_ptr<const TrainedState>>> guides_;
    uint64_t fetchedBlobs_ = 0, fetchedBytes_ = 0, cachedBlobs_ = 0;
    WorkerMetrics metrics_;
};

}  // namespace tessera::workersvc
