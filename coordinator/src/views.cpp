// What clients and the dashboard see: job and worker listings, events, results and
// previews, tile statistics, blocklists and the metrics, all read under the lock.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "coordinator.h"
#include "tessera/error.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;

namespace {

std::string readWhole(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    if (!in) throwError("cannot read {}", p.string());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
}

}  // namespace

void Coordinator::pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                            const std::string& worker, int unit) {
    j.events.push(j.event(kind, message, worker, unit));
    eventCv_.notify_all();
}

Status Coordinator::getJob(const std::string& id, v1::JobInfo* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = jobs_.find(id);
    if (!j) return unknownJob(id);
    j->describe(storage_.message(), out);
    return Status::OK;
}

std::vector<v1::JobInfo> Coordinator::listJobs(uint32_t pageSize, const std::string& pageToken,
                                               std::string* next) {
    if (pageSize == 0 || pageSize > kMaxPageSize) pageSize = kMaxPageSize;
    // The token is the submission order of the last job of the previous page: stable while
    // jobs come and go.
    uint64_t after = 0;
    if (!pageToken.empty()) {
        char* end = nullptr;
        after = std::strtoull(pageToken.c_str(), &end, 10);
        if (*end) after = std::numeric_limits<uint64_t>::max();  // no job follows a bad token
    }
    std::lock_guard<std::mutex> g(mu_);
    bool more = false;
    const std::vector<const Job*> v = jobs_.page(after, pageSize, &more);
    std::vector<v1::JobInfo> out;
    for (const Job* j : v) j->describe(storage_.message(), &out.emplace_back());
    if (next) *next = more ? std::to_string(v.back()->order) : "";
    return out;
}

std::vector<v1::WorkerInfo> Coordinator::listWorkers() {
    std::lock_guard<std::mutex> g(mu_);
    std::vector<v1::WorkerInfo> out;
    const std::map<std::string, WorkerUse> use = workerUse();
    const WorkerUse none;
    for (auto& [id, w] : workers_.all()) {
        auto u = use.find(id);
        fillWorker(id, w, u == use.end() ? none : u->second, &out.emplace_back());
    }
    return out;
}

Status Coordinator::preview(const std::string& id, float exposure, std::string* png,
                            uint64_t* sppReached) {
    std::lock_guard<std::mutex> one(resolveMu_);
    Image img;
    std::string exr;
    {
        std::unique_lock<std::mutex> g(mu_);
        awaitPartial(g, id);
        Job* j = jobs_.find(id);
        if (!j) return unknownJob(id);
        *sppReached = j->units.sppReached();
        if (farm::isTerminal(j->rec.state)) {
            if (j->rec.resultExr.empty())
                return Status(StatusCode::FAILED_PRECONDITION,
                              fmt::format("job {} is {} and nothing of it was merged", id,
                                          farm::stateName(j->rec.state)));
            exr = j->rec.resultExr;
        } else {
            img = j->hasBuffer() ? j->image() : Image(j->rec.spec.width(), j->rec.spec.height());
        }
    }
    try {
        if (!exr.empty()) img = readExr(exr);
        *png = encodePng(img, exposure);
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

Status Coordinator::tileStats(const std::string& id, std::vector<TileStat>* out) {
    std::lock_guard<std::mutex> g(mu_);
    Job* j = jobs_.find(id);
    if (!j) return unknownJob(id);
    *out = j->tileStats();
    return Status::OK;
}

std::map<std::string, std::vector<std::string>> Coordinator::blocklists() {
    std::lock_guard<std::mutex> g(mu_);
    return jobs_.blocklists(opts_.blocklistAfter);
}

Coordinator::Metrics Coordinator::metrics() {
    std::lock_guard<std::mutex> g(mu_);
    Metrics m;
    for (auto& [id, jp] : jobs_.all()) {
        const Job& j = *jp;
        ++m.jobsByState[j.rec.state];
        m.unitsDone += j.units.done();
        m.unitsLeased += j.units.leased();
        m.unitsPending += j.units.pendingCount();
        m.duplicatesDropped += j.rec.duplicates;
        m.failedAttempts += j.rec.failedAttempts;
        // A done job's buffer is freed; its record keeps the count.
        m.invalidSamples += j.hasBuffer() ? j.acc().invalidSamples() : j.rec.invalidSamples;
    }
    m.leasesActive = leases_.activeCount();
    m.leaseExpiries = leaseExpiries_;
    m.workersRegistered = workers_.size();
    m.workersOnline = workers_.onlineCount();
    m.merges = merges_;
    m.mergeSeconds = mergeSeconds_;
    m.tileBytesReceived = tileBytes_;
    m.storageFailing = storage_.failing();
    m.storageErrors = storage_.errors();
    m.bufferBytesReserved = jobs_.memoryReserved();
    m.bufferBytesLimit = opts_.limits.maxMemory;
    return m;
}

Status Coordinator::result(const std::string& id, bool partial, v1::ResultFormat format,
                           std::string* bytes, uint64_t* sppReached, bool* final) {
    // One image resolved at a time (its bytes are counted once in the memory bound).
    std::lock_guard<std::mutex> one(resolveMu_);
    Image img;
    ExrAttributes meta;
    std::string file;
    {
        std::unique_lock<std::mutex> g(mu_);
        awaitPartial(g, id);
        Job* j = jobs_.find(id);
        if (!j) return unknownJob(id);
        *sppReached = j->units.sppReached();
        *final = j->rec.state == v1::JOB_STATE_DONE;
        if (!*final && !partial)
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("job {} is {}; ask for the partial image instead", id,
                                      farm::stateName(j->rec.state)));
        if (farm::isTerminal(j->rec.state)) {
            if (j->rec.resultExr.empty())
                return Status(StatusCode::FAILED_PRECONDITION,
                              fmt::format("job {} is {} and nothing of it was merged", id,
                                          farm::stateName(j->rec.state)));
            file = *final && format == v1::RESULT_FORMAT_PNG ? j->rec.resultPng : j->rec.resultExr;
        } else {
            img = j->hasBuffer() ? j->image() : Image(j->rec.spec.width(), j->rec.spec.height());
            meta = j->metadata(/*partial=*/true);
        }
    }
    try {
        if (!file.empty()) {
            // A done job's files as written; a partial one's PNG is made from its EXR.
            const bool convert = format == v1::RESULT_FORMAT_PNG && !*final;
            *bytes = convert ? encodePng(readExr(file)) : readWhole(file);
        } else if (format == v1::RESULT_FORMAT_PNG) {
            *bytes = encodePng(img);
        } else {
            static std::atomic<uint64_t> n{0};
            fs::path tmp = tmpDir_ / fmt::format("partial-{}-{}.exr", id, ++n);
            writeExr(tmp.string(), img, meta);
            *bytes = readWhole(tmp);
            fs::remove(tmp);
        }
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

}  // namespace tessera::coord
