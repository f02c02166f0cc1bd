// The facade (coordinator.h): each call hands over to its manager, most with the farm's
// lock taken; two background threads expire leases and write checkpoints, partial images
// and retention.
#include "coordinator.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "random_id.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using Lock = std::unique_lock<std::mutex>;
using Guard = std::lock_guard<std::mutex>;

Coordinator::Coordinator(CoordinatorOptions opts, std::unique_ptr<StateStore> store)
    : s_(std::move(opts), std::move(store)),
      // Seen within three lease periods (and at least ten seconds): the listing's rule.
      fleet_(std::max(s_.opts.leaseTtl * 3, std::chrono::milliseconds(10000)),
             std::max(s_.opts.endedLeaseKeep, s_.opts.leaseTtl * 4), s_.opts.maxEndedLeases,
             s_.workCv) {
    fs::create_directories(s_.resultsDir);
    fs::create_directories(s_.tmpDir);
    fs::create_directories(s_.jobsDir);
    // What a killed coordinator left half-written: uploads, partial images being streamed.
    // No other process owns these (one coordinator per state folder).
    if (size_t n = s_.blobs.removeTemporaries(); n > 0)
        spdlog::warn("event=partial-uploads-removed count={} dir={}", n, s_.blobs.dir().string());
    std::error_code ec;
    for (auto& e : fs::directory_iterator(s_.tmpDir, ec)) fs::remove_all(e.path(), ec);
    s_.instance = randomHex(2);
    {
        Lock lk(s_.mu);
        durability_.recover();
        // A restart applies the retention to what it recovered, and removes what no job owns.
        folder_.applyRetention(lk);
        folder_.sweep();
    }
    checkpointer_ = std::thread([this] {
        Lock lk(s_.mu);
        while (!s_.stopping) {
            s_.stopCv.wait_for(lk, std::chrono::milliseconds(500));
            if (s_.stopping) break;
            try {
                // First, as results and previews of ended jobs wait for them.
                life_.writePartials(lk);
                life_.removeLeftFiles();
                // While the state folder fails, a probe finds out when it works again: then
                // long polls hand out units and finished jobs write their results.
                if (s_.storage.failing()) {
                    lk.unlock();
                    const bool works = s_.storage.probe(s_.opts.stateDir, s_.opts.syncFunction);
                    lk.lock();
                    if (works) {
                        life_.retryPendingFinishes(lk);
                        s_.workCv.notify_all();
                    }
                }
                durability_.checkpointDue(lk, false);
                folder_.applyRetention(lk);
            } catch (const std::exception& e) {
                if (!lk.owns_lock()) lk.lock();
                spdlog::error("event=checkpoint-failed error=\"{}\"", e.what());
            }
        }
    });
    reaper_ = std::thread([this] {
        const auto period = std::max(std::chrono::milliseconds(20), s_.opts.leaseTtl / 10);
        Lock lk(s_.mu);
        while (!s_.stopping) {
            s_.workCv.wait_for(lk, period);
            if (s_.stopping) break;
            sched_.expireLeases();
        }
    });
}

Coordinator::~Coordinator() {
    shutdown();
    if (reaper_.joinable()) reaper_.join();
    if (checkpointer_.joinable()) checkpointer_.join();
}

void Coordinator::shutdown() {
    Guard g(s_.mu);
    s_.stopping = true;
    s_.workCv.notify_all();
    s_.bufferCv.notify_all();
    events_.stop();
    s_.stopCv.notify_all();
}

void Coordinator::flush() {
    Lock lk(s_.mu);
    life_.writePartials(lk);
    durability_.checkpointDue(lk, true);
}

void Coordinator::blobStored(const Digest& d) { folder_.blobStored(d); }

bool Coordinator::workersMayFetch(const Digest& d) {
    Guard g(s_.mu);
    return folder_.workersMayFetch(d);
}

std::shared_ptr<const std::string> Coordinator::guideBlob(const Digest& d) {
    Guard g(s_.mu);
    for (const auto& [id, j] : s_.jobs.all())
        if (j->training)
            if (auto b = j->training->blob(d)) return b;
    return nullptr;
}

void Coordinator::holdBlob(const Digest& d) {
    Guard g(s_.mu);
    folder_.holdBlob(d);
}

void Coordinator::applyRetention() {
    Lock lk(s_.mu);
    folder_.applyRetention(lk);
}

Status Coordinator::submit(const v1::JobSpec& spec, std::string* jobId, const std::string& client) {
    v1::JobSpec copy = spec;
    Lock lk(s_.mu);
    return life_.submit(lk, std::move(copy), jobId, client);
}

Status Coordinator::getJob(const std::string& id, v1::JobInfo* out) {
    Guard g(s_.mu);
    return views_.getJob(id, out);
}

std::vector<v1::JobInfo> Coordinator::listJobs(uint32_t pageSize, const std::string& pageToken,
                                               std::string* next) {
    Guard g(s_.mu);
    return views_.listJobs(pageSize, pageToken, next);
}

Status Coordinator::cancel(const std::string& id, v1::JobState* state) {
    Guard g(s_.mu);
    return life_.cancel(id, state);
}

Status Coordinator::waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                               std::vector<v1::WatchJobReply>* out, bool* ended) {
    return views_.waitEvents(id, after, until, out, ended);
}

void Coordinator::awaitPartial(const std::string& id) {
    // Before resolveMu: the checkpointer, which writes partial images, may be waiting for
    // it to write a final image first.
    Lock lk(s_.mu);
    views_.awaitPartial(lk, id);
}

Status Coordinator::result(const std::string& id, bool partial, v1::ResultFormat fmt,
                           std::string* bytes, uint64_t* sppReached, bool* final) {
    awaitPartial(id);
    Guard one(s_.resolveMu);
    Lock lk(s_.mu);
    return views_.result(lk, id, partial, fmt, bytes, sppReached, final);
}

std::vector<v1::WorkerInfo> Coordinator::listWorkers() {
    Guard g(s_.mu);
    return views_.listWorkers();
}

// The worker side takes the locks it needs itself: registrations and heartbeats only the
// fleet's, a lease and a CompleteWork the farm's once.
Status Coordinator::registerWorker(const v1::RegisterWorkerRequest& req,
                                   v1::RegisterWorkerReply* out) {
    return sched_.registerWorker(req, out);
}

Status Coordinator::lease(const std::string& workerId, std::chrono::milliseconds wait,
                          v1::LeaseWorkReply* out, uint32_t maxUnits) {
    return sched_.lease(workerId, wait, out, maxUnits);
}

Status Coordinator::heartbeat(const v1::HeartbeatRequest& req, v1::HeartbeatReply* out) {
    return sched_.heartbeat(req.worker_id(), req, out);
}

Status Coordinator::complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    return merger_.complete(req, out);
}

void Coordinator::expireLeases() {
    Guard g(s_.mu);
    sched_.expireLeases();
}

Status Coordinator::setPriority(const std::string& id, int priority, v1::JobInfo* out) {
    Guard g(s_.mu);
    return sched_.setPriority(id, priority, out);
}

Status Coordinator::preview(const std::string& id, float exposure, std::string* png,
                            uint64_t* sppReached) {
    awaitPartial(id);
    Guard one(s_.resolveMu);
    Lock lk(s_.mu);
    return views_.preview(lk, id, exposure, png, sppReached);
}

Status Coordinator::tileStats(const std::string& id, std::vector<TileStat>* out) {
    Guard g(s_.mu);
    return views_.tileStats(id, out);
}

Status Coordinator::convergence(const std::string& id, std::vector<ConvergencePoint>* out) {
    Lock lk(s_.mu);
    return logs_.convergence(lk, id, out);
}

Status Coordinator::convergenceLog(const std::string& id, std::string* csv) {
    Lock lk(s_.mu);
    return logs_.convergenceLog(lk, id, csv);
}

std::map<std::string, std::vector<std::string>> Coordinator::blocklists() {
    Guard g(s_.mu);
    return views_.blocklists();
}

Coordinator::Metrics Coordinator::metrics() {
    Guard g(s_.mu);
    return views_.metrics();
}

Status Coordinator::retry(const std::string& id, v1::JobInfo* out) {
    Guard g(s_.mu);
    return ops_.retry(id, out);
}

Status Coordinator::pause(const std::string& id, v1::JobInfo* out) {
    Guard g(s_.mu);
    return ops_.pause(id, out);
}

Status Coordinator::resume(const std::string& id, v1::JobInfo* out) {
    Guard g(s_.mu);
    return ops_.resume(id, out);
}

Status Coordinator::extend(const std::string& id, uint64_t spp, double targetError,
                           v1::JobInfo* out) {
    Lock lk(s_.mu);
    return ops_.extend(lk, id, spp, targetError, out);
}

Status Coordinator::remove(const std::string& id, v1::JobState* before) {
    Lock lk(s_.mu);
    Status st = ops_.remove(lk, id, before);
    if (st.ok()) merger_.unitLogs().remove(id);
    return st;
}

Status Coordinator::units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out) {
    Guard g(s_.mu);
    return views_.units(req, out);
}

Status Coordinator::setWorkerMode(const std::string& worker, v1::WorkerMode mode,
                                  std::vector<v1::WorkerInfo>* out) {
    Guard g(s_.mu);
    return ops_.setWorkerMode(worker, mode, out);
}

Status Coordinator::clearBlocklist(const std::string& worker, const std::string& jobId,
                                   std::vector<std::string>* cleared) {
    Guard g(s_.mu);
    return ops_.clearBlocklist(worker, jobId, cleared);
}

Status Coordinator::deregisterWorker(const std::string& workerId) {
    Guard g(s_.mu);
    return sched_.deregisterWorker(workerId);
}

}  // namespace tessera::coord
