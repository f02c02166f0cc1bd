// What clients and the dashboard read: jobs and their events, workers, results and
// previews, tile statistics, the unit list, blocklists and the metrics.
#pragma once

#include <grpcpp/support/status.h>

#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "farm_state.h"
#include "fleet.h"
#include "job.h"
#include "job_events.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class Views {
public:
    Views(FarmState& s, const Fleet& fleet, JobEvents& events)
        : s_(s), fleet_(fleet), events_(events) {}

    static constexpr uint32_t kMaxPageSize = 1000;
    struct Metrics {
        std::map<v1::JobState, uint64_t> jobsByState;
        uint64_t unitsDone = 0, unitsLeased = 0, unitsPending = 0;
        uint64_t leasesActive = 0, leaseExpiries = 0, duplicatesDropped = 0;
        uint64_t failedAttempts = 0, invalidSamples = 0;
        uint64_t workersRegistered = 0, workersOnline = 0;
        uint64_t merges = 0, tileBytesReceived = 0;
        double mergeSeconds = 0;
        bool storageFailing = false;
        uint64_t storageErrors = 0;
        uint64_t bufferBytesReserved = 0, bufferBytesLimit = 0;
    };

    // Every function but waitEvents is called with s.mu held; those given the lock release
    // it where they say and hold it again when they return.
    grpc::Status getJob(const std::string& id, v1::JobInfo* out);
    // A page of jobs in submission order after the one `pageToken` names (empty: from the
    // first); *next is the token of the following page, empty after the last.
    std::vector<v1::JobInfo> listJobs(uint32_t pageSize, const std::string& pageToken,
                                      std::string* next);
    // Events with sequence > `after`; waits until there is one, the job ends, `until`
    // passes or the coordinator stops. Sets *ended when the job's last event has been
    // returned. Takes the farm's lock once, to find the job; waits under JobEvents' lock.
    grpc::Status waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                            std::vector<v1::WatchJobReply>* out, bool* ended);
    // With s.resolveMu held too (one image resolved at a time): the final image's file or a
    // partial one, encoded without s.mu.
    grpc::Status result(std::unique_lock<std::mutex>& lk, const std::string& id, bool partial,
                        v1::ResultFormat fmt, std::string* bytes, uint64_t* sppReached,
                        bool* final);
    // The same for an 8-bit sRGB PNG with `exposure` stops applied: the final image once
    // done, else the accumulation buffer as it stands.
    grpc::Status preview(std::unique_lock<std::mutex>& lk, const std::string& id, float exposure,
                         std::string* png, uint64_t* sppReached);
    grpc::Status tileStats(const std::string& id, std::vector<TileStat>* out);
    grpc::Status units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out);
    std::vector<v1::WorkerInfo> listWorkers();
    // The workers of these ids, as listWorkers shows them.
    void describeWorkers(const std::vector<std::string>& ids,
                         std::vector<v1::WorkerInfo>* out) const;
    // Worker id -> ids of the jobs it is blocklisted from.
    std::map<std::string, std::vector<std::string>> blocklists();
    Metrics metrics();
    // Waits (up to a minute) while the job's partial image is being written.
    void awaitPartial(std::unique_lock<std::mutex>& lk, const std::string& id);

private:
    // What fillWorker shows of the leases and blocklists, for every worker in one pass over
    // each: a listing would otherwise scan every lease and job once per worker, under the lock.
    struct WorkerUse {
        uint32_t leases = 0;
        std::set<std::string> jobs, blocklisted;
    };
    // Under the fleet's lock, from its leases and the jobs' blocklists (`blocked`).
    std::map<std::string, WorkerUse> workerUse(
        const LeaseTable& leases,
        const std::map<std::string, std::vector<std::string>>& blocked) const;
    void fillWorker(const WorkerRegistry& workers, const std::string& id, const Worker& w,
                    const WorkerUse& use, v1::WorkerInfo* out) const;

    FarmState& s_;
    const Fleet& fleet_;
    JobEvents& events_;
};

}  // namespace tessera::coord
