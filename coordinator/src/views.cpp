// What clients and the dashboard read (views.h).
#include "views.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "retention.h"
#include "scheduling.h"
#include "tessera/error.h"
#include "tessera/image.h"

namespace tessera::coord {

namespace fs = std::filesystem;
using grpc::Status;
using grpc::StatusCode;
using Lease = LeaseTable::Lease;

namespace {

std::string readWhole(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    if (!in) throwError("cannot read {}", p.string());
    std::ostringstream ss;
    ss << in.rdbuf();
    return std::move(ss).str();
}

// Why the job gets no units now (JobInfo.waiting_reason): no online worker that takes work
// has the tags it requires. It is not failed for it: such a worker may come.
std::string waitingReason(const Fleet& fleet, const Job& j) {
    if (farm::isTerminal(j.rec.state) || j.rec.spec.require_tags().empty()) return {};
    const bool taker = fleet.read([&](const WorkerRegistry& workers, const LeaseTable&) {
        for (const auto& [id, w] : workers.all())
            if (workers.online(w) && workers.takesWork(id) &&
                hasTags(w.host.tags, j.rec.spec.require_tags()))
                return true;
        return false;
    });
    if (taker) return {};
    return fmt::format(
        "waiting for a worker with tag{} {}: no online worker that takes work has {}",
        j.rec.spec.require_tags_size() > 1 ? "s" : "", fmt::join(j.rec.spec.require_tags(), ","),
        j.rec.spec.require_tags_size() > 1 ? "them all" : "it");
}

// What JobInfo shows beyond Job::describe: its owner, its tags and why it waits.
void describeMore(const Fleet& fleet, const Job& j, v1::JobInfo* out) {
    out->set_owner(j.rec.client);
    *out->mutable_require_tags() = j.rec.spec.require_tags();
    out->set_waiting_reason(waitingReason(fleet, j));
}

}  // namespace

void Views::awaitPartial(std::unique_lock<std::mutex>& lk, const std::string& id) {
    for (Job* j = s_.jobs.find(id); j && j->partialPending; j = s_.jobs.find(id)) {
        if (s_.partialCv.wait_for(lk, std::chrono::seconds(60)) == std::cv_status::timeout) break;
    }
}

Status Views::waitEvents(const std::string& id, uint64_t after, Clock::time_point until,
                         std::vector<v1::WatchJobReply>* out, bool* ended) {
    *ended = false;
    {
        const std::lock_guard<std::mutex> g(s_.mu);
        const Job* j = s_.jobs.find(id);
        if (!j) return unknownJob(id);
        // A job recovered at a restart has no events of this run yet.
        events_.open(id, farm::isTerminal(j->rec.state));
    }
    switch (events_.wait(id, after, until, out)) {
        case JobEvents::Wait::Ended: *ended = true; break;
        case JobEvents::Wait::Deleted:
            return Status(StatusCode::NOT_FOUND, fmt::format("job '{}' was deleted", id));
        case JobEvents::Wait::Stopping:
            return Status(StatusCode::UNAVAILABLE, "the coordinator is stopping");
        case JobEvents::Wait::Events:
        case JobEvents::Wait::TimedOut: break;
    }
    return Status::OK;
}

Status Views::getJob(const std::string& id, v1::JobInfo* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    j->describe(s_.storage.message(), out);
    describeMore(fleet_, *j, out);
    return Status::OK;
}

std::vector<v1::JobInfo> Views::listJobs(uint32_t pageSize, const std::string& pageToken,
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
    bool more = false;
    const std::vector<const Job*> v = s_.jobs.page(after, pageSize, &more);
    std::vector<v1::JobInfo> out;
    for (const Job* j : v) {
        j->describe(s_.storage.message(), &out.emplace_back());
        describeMore(fleet_, *j, &out.back());
    }
    if (next) *next = more ? std::to_string(v.back()->order) : "";
    return out;
}

std::vector<v1::WorkerInfo> Views::listWorkers() {
    std::vector<v1::WorkerInfo> out;
    const auto blocked = s_.jobs.blocklists(s_.opts.blocklistAfter);
    fleet_.read([&](const WorkerRegistry& workers, const LeaseTable& leases) {
        const std::map<std::string, WorkerUse> use = workerUse(leases, blocked);
        const WorkerUse none;
        for (auto& [id, w] : workers.all()) {
            // A worker restarted under its name while its old record was still online: the
            // old one leaves the list once it is offline.
            if (!workers.online(w) && workers.superseded(id, w)) continue;
            auto u = use.find(id);
            fillWorker(workers, id, w, u == use.end() ? none : u->second, &out.emplace_back());
        }
    });
    return out;
}

Status Views::preview(std::unique_lock<std::mutex>& lk, const std::string& id, float exposure,
                      std::string* png, uint64_t* sppReached) {
    Image img;
    std::string exr;
    {
        awaitPartial(lk, id);
        Job* j = s_.jobs.find(id);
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
    lk.unlock();
    const Relock relock(lk);
    try {
        if (!exr.empty()) img = readExr(exr);
        *png = encodePng(img, exposure);
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

Status Views::tileStats(const std::string& id, std::vector<TileStat>* out) {
    Job* j = s_.jobs.find(id);
    if (!j) return unknownJob(id);
    *out = j->tileStats();
    return Status::OK;
}

std::map<std::string, std::vector<std::string>> Views::blocklists() {
    return s_.jobs.blocklists(s_.opts.blocklistAfter);
}

Views::Metrics Views::metrics() {
    Metrics m;
    for (auto& [id, jp] : s_.jobs.all()) {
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
    fleet_.read([&](const WorkerRegistry& workers, const LeaseTable& leases) {
        m.leasesActive = leases.activeCount();
        m.workersRegistered = workers.size();
        m.workersOnline = workers.onlineCount();
    });
    m.leaseExpiries = fleet_.expired();
    m.merges = s_.merges;
    m.mergeSeconds = s_.mergeSeconds;
    m.tileBytesReceived = s_.tileBytes;
    m.storageFailing = s_.storage.failing();
    m.storageErrors = s_.storage.errors();
    m.bufferBytesReserved = s_.jobs.memoryReserved();
    m.bufferBytesLimit = s_.opts.limits.maxMemory;
    return m;
}

Status Views::result(std::unique_lock<std::mutex>& lk, const std::string& id, bool partial,
                     v1::ResultFormat format, std::string* bytes, uint64_t* sppReached,
                     bool* final) {
    Image img;
    ExrAttributes meta;
    std::string file;
    {
        awaitPartial(lk, id);
        Job* j = s_.jobs.find(id);
        if (!j) return unknownJob(id);
        *sppReached = j->units.sppReached();
        *final = j->rec.state == v1::JOB_STATE_DONE;
        if (!*final && !partial)
            return Status(StatusCode::FAILED_PRECONDITION,
                          fmt::format("job {} is {}: it has no final image yet", id,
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
    lk.unlock();
    const Relock relock(lk);
    try {
        if (!file.empty()) {
            // A done job's files as written; a partial one's PNG is made from its EXR.
            const bool convert = format == v1::RESULT_FORMAT_PNG && !*final;
            *bytes = convert ? encodePng(readExr(file)) : readWhole(file);
        } else if (format == v1::RESULT_FORMAT_PNG) {
            *bytes = encodePng(img);
        } else {
            static std::atomic<uint64_t> n{0};
            fs::path tmp = s_.tmpDir / fmt::format("partial-{}-{}.exr", id, ++n);
            writeExr(tmp.string(), img, meta);
            *bytes = readWhole(tmp);
            fs::remove(tmp);
        }
    } catch (const std::exception& e) {
        return Status(StatusCode::INTERNAL, e.what());
    }
    return Status::OK;
}

std::map<std::string, Views::WorkerUse> Views::workerUse(
    const LeaseTable& leases,
    const std::map<std::string, std::vector<std::string>>& blocked) const {
    std::map<std::string, WorkerUse> use;
    for (const auto& [lid, l] : leases.active()) {
        WorkerUse& u = use[l.workerId];
        ++u.leases;
        u.jobs.insert(l.jobId);
    }
    for (auto& [worker, jobs] : blocked) use[worker].blocklisted.insert(jobs.begin(), jobs.end());
    return use;
}

void Views::describeWorkers(const std::vector<std::string>& ids,
                            std::vector<v1::WorkerInfo>* out) const {
    std::map<std::string, std::vector<std::string>> blocked;
    for (const auto& [jid, j] : s_.jobs.all())
        for (const std::string& id : ids)
            if (auto f = j->rec.workerFailures.find(id);
                f != j->rec.workerFailures.end() && f->second >= s_.opts.blocklistAfter)
                blocked[id].push_back(jid);
    fleet_.read([&](const WorkerRegistry& workers, const LeaseTable& leases) {
        const std::map<std::string, WorkerUse> use = workerUse(leases, blocked);
        const WorkerUse none;
        for (const std::string& id : ids)
            if (const Worker* w = workers.find(id)) {
                auto u = use.find(id);
                fillWorker(workers, id, *w, u == use.end() ? none : u->second,
                           &out->emplace_back());
            }
    });
}

void Views::fillWorker(const WorkerRegistry& workers, const std::string& id, const Worker& w,
                       const WorkerUse& use, v1::WorkerInfo* i) const {
    i->set_worker_id(id);
    i->set_name(w.rec.name);
    i->set_threads(w.rec.threads);
    i->set_memory_bytes(w.rec.memoryBytes);
    i->set_version(w.rec.version);
    i->set_online(workers.online(w));
    i->set_stopped(w.stopped);
    i->set_leases(use.leases);
    for (const auto& j : use.jobs) i->add_job_ids(j);
    for (const auto& j : use.blocklisted) i->add_blocklisted_job_ids(j);
    i->set_units_done(w.done);
    i->set_units_failed(w.failed);
    i->set_last_seen_unix(w.lastSeenUnix);
    i->set_mode(workers.modeOf(w.rec.name));
    i->set_late(workers.late(w, s_.opts.leaseTtl));
    i->set_host_name(w.host.hostName);
    i->set_cpu_model(w.host.cpuModel);
    i->set_cores(w.host.cores);
    i->set_isa(w.host.isa);
    i->set_load(w.host.load);
    for (const std::string& t : w.host.tags) i->add_tags(t);
}

Status Views::units(const v1::ListUnitsRequest& req, v1::ListUnitsReply* out) {
    Job* jp = s_.jobs.find(req.job_id());
    if (!jp) return unknownJob(req.job_id());
    const Job& j = *jp;
    // Who holds each leased unit, by name.
    std::map<uint32_t, std::string> leased;
    fleet_.read([&](const WorkerRegistry& workers, const LeaseTable& leases) {
        for (const auto& [lid, l] : leases.active())
            if (l.jobId == j.rec.id) leased[l.unit] = workers.nameOf(l.workerId);
    });
    uint32_t matched = 0;
    for (uint32_t u = 0; u < j.units.size(); ++u) {
        const Unit& unit = j.units[u];
        if (req.failed_only() && unit.attempts == 0 && !j.failures.count(u)) continue;
        if (matched++ < req.offset()) continue;
        if (req.limit() && uint32_t(out->units_size()) >= req.limit()) continue;
        v1::UnitInfo* i = out->add_units();
        const auto [tile, pass] = j.units.id(u);
        i->set_unit(u);
        i->set_tile(tile);
        i->set_pass(pass);
        const Rect& r = j.units.tiles()[tile];
        farm::toProto(r, i->mutable_rect());
        i->set_sample_begin(j.units.passes()[pass].begin);
        i->set_sample_end(j.units.passes()[pass].end);
        v1::UnitState st = v1::UNIT_STATE_PENDING;
        switch (unit.state) {
            case UnitState::Pending:
                st = j.units.scheduled(u) ? v1::UNIT_STATE_PENDING : v1::UNIT_STATE_UNSCHEDULED;
                break;
            case UnitState::Leased: st = v1::UNIT_STATE_LEASED; break;
            case UnitState::Merging: st = v1::UNIT_STATE_MERGING; break;
            case UnitState::Done: st = v1::UNIT_STATE_DONE; break;
        }
        // A finished job's units are all done, also after a restart that kept only its record.
        if (j.rec.state == v1::JOB_STATE_DONE && st != v1::UNIT_STATE_UNSCHEDULED &&
            !j.units.adaptive())
            st = v1::UNIT_STATE_DONE;
        // The unit whose attempts ran out is what failed the job.
        if (j.rec.state == v1::JOB_STATE_FAILED && st != v1::UNIT_STATE_DONE &&
            unit.attempts >= s_.opts.maxAttempts)
            st = v1::UNIT_STATE_FAILED;
        i->set_state(st);
        i->set_attempts(uint32_t(unit.attempts));
        if (auto f = j.failures.find(u); f != j.failures.end())
            for (const auto& a : f->second) *i->add_failures() = a;
        if (auto l = leased.find(u); l != leased.end()) {
            i->set_worker(l->second);
        } else if (unit.by > 0 && unit.by <= j.unitWorkers.size()) {
            i->set_worker(j.unitWorkers[unit.by - 1]);
        }
        i->set_render_seconds(unit.seconds);
    }
    out->set_total(matched);
    return Status::OK;
}

}  // namespace tessera::coord
