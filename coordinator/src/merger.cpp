// The merger (merger.h): a returned tile is checked against its unit's contract, decoded
// outside the lock, made durable in the job's journal (group commit) and merged exactly
// once; a job whose units are all in writes its result.
#include "merger.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <new>

#include "lifecycle.h"
#include "scheduler.h"
#include "tessera/error.h"
#include "tessera/farm/utf8.h"
#include "tessera/weighted_tile.h"
#include "tile_check.h"

namespace tessera::coord {

using grpc::Status;
using grpc::StatusCode;
using Lease = LeaseTable::Lease;

Status Merger::complete(std::unique_lock<std::mutex>& lk, const v1::CompleteWorkRequest& req,
                        v1::CompleteWorkReply* out) {
    if (req.release_lease_ids_size() > int(kMaxLeasesPerWorker))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a result gives back at most {} leases, not {}",
                                  kMaxLeasesPerWorker, req.release_lease_ids_size()));
    if (req.more_results_size() >= int(kMaxResultsPerCall))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a call carries at most {} results, not {}", kMaxResultsPerCall,
                                  req.more_results_size() + 1));
    std::vector<ResultIn> in;
    in.reserve(size_t(req.more_results_size()) + 1);
    in.push_back({&req.lease_id(), req.has_tile_exr() ? &req.tile_exr() : nullptr,
                  req.has_error() ? &req.error() : nullptr, req.render_seconds(), req.cpu_seconds(),
                  &req.unit_log()});
    for (const v1::UnitResult& r : req.more_results())
        in.push_back({&r.lease_id(), r.has_tile_exr() ? &r.tile_exr() : nullptr,
                      r.has_error() ? &r.error() : nullptr, r.render_seconds(), r.cpu_seconds(),
                      &r.unit_log()});
    LogsByJob unitLogs;
    std::vector<ResultOut> res = completeResults(lk, req.worker_id(), in, &unitLogs);
    // Under the lock, so that a job deleted meanwhile gets no file again; small appends, not
    // synced.
    for (auto& [jobId, entries] : unitLogs)
        if (s_.jobs.find(jobId)) unitLogs_.record(jobId, std::move(entries));
    // One result: its refusal is the call's, as for workers that send one at a time.
    const bool batch = !req.more_results().empty();
    if (!batch && !res[0].status.ok()) return res[0].status;
    out->set_merged(res[0].merged);
    out->set_note(res[0].status.ok() ? res[0].note : res[0].status.error_message());
    if (batch)
        for (const ResultOut& r : res) {
            v1::UnitOutcome* o = out->add_outcomes();
            o->set_merged(r.merged);
            o->set_code(int32_t(r.status.error_code()));
            o->set_note(r.status.ok() ? r.note : r.status.error_message());
        }
    if (req.want_units() == 0 && req.release_lease_ids().empty()) return Status::OK;
    // After the results are recorded, so that the next units are chosen knowing them (a
    // failure counts against the worker before it gets more of the job).
    sched_.release(req.worker_id(), req.release_lease_ids());
    if (req.want_units() > 0 && s_.workers.has(req.worker_id()) && !s_.storage.failing() &&
        !s_.stopping)
        sched_.grant(req.worker_id(), req.want_units(), out->mutable_next());
    return Status::OK;
}

// A result of the call that is decoded and, if sound, made durable and merged.
struct Merger::Incoming {
    size_t index = 0;  // into the call's results
    std::string jobId;
    uint32_t unit = 0;
    TileContract want;
    bool needBuffer = false;  // this result's call allocates the job's merge buffers
    Clock::time_point start{};
    WeightedTile tile;
    std::string bad;  // why the tile is refused; empty: sound
    uint32_t crc = 0;
    job::JobImage fresh;  // the job's merge buffers, when needBuffer
    std::shared_ptr<Journal> journal;
    uint64_t ticket = 0;  // its journal record; 0: not appended
    std::string ioError;
};

void Merger::drop(ResultOut& o, std::string note) {
    o.merged = false;
    o.note = std::move(note);
}

void Merger::noteLog(LogsByJob* logs, const Job& j, uint32_t unit, const std::string& workerId,
                     const ResultIn& r, bool failed) const {
    if (!r.unitLog || r.unitLog->empty()) return;  // a worker that sends none
    UnitLogEntry& e = (*logs)[j.rec.id].emplace_back();
    e.unit = unit;
    e.attempt = uint32_t(std::max(0, j.units[unit].attempts)) + 1;
    e.failed = failed;
    e.timeUnix = farm::nowUnix();
    e.worker = s_.workers.nameOf(workerId);
    // Cut before it is kept (UnitLogs::record): the whole of a hostile worker's text is
    // never copied.
    e.text = UnitLogs::bounded(*r.unitLog, &e.cut);
}

std::vector<Merger::ResultOut> Merger::completeResults(std::unique_lock<std::mutex>& lk,
                                                       const std::string& workerId,
                                                       const std::vector<ResultIn>& in,
                                                       LogsByJob* unitLogs) {
    std::vector<ResultOut> out(in.size());
    std::vector<Incoming> work = admitResults(workerId, in, out, unitLogs);
    if (work.empty()) return out;

    // Decoding and checking every value is the expensive part: without the lock.
    lk.unlock();
    decodeResults(in, work);
    lk.lock();

    installBuffers(lk, work);
    appendResults(workerId, in, work, out, unitLogs);
    syncJournals(lk, work);
    const std::vector<std::string> finishing = mergeResults(workerId, in, work, out, unitLogs);
    // The final images are written without the lock: at 4K their encoding takes seconds,
    // which every call would otherwise wait for.
    for (const std::string& id : finishing) life_.finishUnlocked(lk, id);
    return out;
}

std::vector<Merger::Incoming> Merger::admitResults(const std::string& workerId,
                                                   const std::vector<ResultIn>& in,
                                                   std::vector<ResultOut>& out,
                                                   LogsByJob* unitLogs) {
    std::vector<Incoming> work;
    s_.workers.touch(workerId);
    for (size_t i = 0; i < in.size(); ++i) {
        const std::string& lid = *in[i].leaseId;
        const Lease* active = s_.leases.find(lid);
        const LeaseTable::Ended* ended = active ? nullptr : s_.leases.ended(lid);
        if (!active && !ended) {
            out[i].status =
                Status(StatusCode::NOT_FOUND, fmt::format("unknown lease '{}'", lid.substr(0, 64)));
            continue;
        }
        // Only the worker the lease was handed to may complete or fail it: anything else
        // would let one worker void another's work.
        if ((active ? active->workerId : ended->workerId) != workerId) {
            out[i].status = Status(
                StatusCode::PERMISSION_DENIED,
                fmt::format("lease {} was not handed to worker '{}'", lid, workerId.substr(0, 64)));
            continue;
        }
        if (ended && ended->completed) {
            drop(out[i], "lease already completed");
            continue;
        }
        if (ended) {
            Job* j = s_.jobs.find(ended->jobId);
            if (j && in[i].tileExr) ++j->rec.duplicates;
            spdlog::info("job={} worker={} lease={} event=late-result dropped", ended->jobId,
                         workerId, lid);
            s_.leases.markCompleted(lid);
            drop(out[i], "lease expired or revoked: result dropped");
            continue;
        }
        Job& j = *s_.jobs.find(active->jobId);
        const uint32_t unit = active->unit;
        if (!in[i].tileExr) {
            s_.leases.end(lid, /*completed=*/true);
            // Cut on a character boundary: listings and records carry it as UTF-8.
            const std::string msg = in[i].error
                                        ? farm::boundedText(*in[i].error, kMaxMessageTextBytes)
                                        : "the worker sent no result";
            noteLog(unitLogs, j, unit, workerId, in[i], /*failed=*/true);
            sched_.failUnit(j, unit, workerId, msg);
            drop(out[i], "failure recorded");
            continue;
        }
        // Nothing can be made durable now: the lease stays, the worker retries later.
        if (s_.storage.failing()) {
            out[i].status = Status(
                StatusCode::UNAVAILABLE,
                fmt::format("the coordinator cannot record results now: {}", s_.storage.message()));
            continue;
        }
        Incoming& r = work.emplace_back();
        r.index = i;
        r.jobId = j.rec.id;
        r.unit = unit;
        r.want = j.contract(unit);
        // One call allocates; the results that arrive meanwhile wait for its buffer
        // instead of each allocating one (a fleet's first wave would otherwise hold one
        // per worker).
        r.needBuffer = !j.hasBuffer() && !j.allocatingBuffer;
        if (r.needBuffer) j.allocatingBuffer = true;
    }
    return work;
}

void Merger::decodeResults(const std::vector<ResultIn>& in, std::vector<Incoming>& work) {
    for (Incoming& r : work) {
        r.start = Clock::now();
        const std::string& bytes = *in[r.index].tileExr;
        r.bad = decodeResult(r.want, bytes, &r.tile);
        if (r.bad.empty()) r.crc = Journal::checksum(bytes);
        // A job's first merge allocates its buffers (136 bytes a pixel: seconds for a large
        // image), here rather than under the lock that every call needs.
        if (r.bad.empty() && r.needBuffer) {
            try {
                r.fresh.reset(r.want.imageWidth, r.want.imageHeight);
            } catch (const std::bad_alloc&) {
                // The waiting results are released below all the same; the merge allocates
                // again under the lock and, should that fail too, fails the job with why.
                r.fresh = job::JobImage();
            }
        }
    }
}

void Merger::installBuffers(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work) {
    // This call's own allocations first: a later result of the same job waits for them.
    bool allocated = false;
    for (Incoming& r : work) {
        if (!r.needBuffer) continue;
        if (Job* jp = s_.jobs.find(r.jobId)) {
            if (!jp->hasBuffer() && r.fresh.width() > 0 && !farm::isTerminal(jp->rec.state))
                jp->merged = std::move(r.fresh);
            jp->allocatingBuffer = false;
        }
        allocated = true;
    }
    if (allocated) s_.bufferCv.notify_all();
    for (Incoming& r : work) {
        if (r.needBuffer) continue;
        s_.bufferCv.wait(lk, [&] {
            Job* jp = s_.jobs.find(r.jobId);
            return !jp || !jp->allocatingBuffer || s_.stopping;
        });
    }
}

void Merger::appendResults(const std::string& workerId, const std::vector<ResultIn>& in,
                           std::vector<Incoming>& work, std::vector<ResultOut>& out,
                           LogsByJob* unitLogs) {
    // Durable before acknowledged: each sound result's journal record is appended now and
    // synced afterwards (syncJournals), outside the lock, once per journal for the whole call
    // (and, by group commit, for every merge that arrives meanwhile), before it is merged and
    // the worker told.
    for (Incoming& r : work) {
        const size_t i = r.index;
        const std::string& lid = *in[i].leaseId;
        const std::string& bytes = *in[i].tileExr;
        s_.tileBytes += bytes.size();
        Job* jp = s_.jobs.find(r.jobId);
        if (!s_.leases.find(lid) || !jp) {
            if (jp) ++jp->rec.duplicates;
            s_.leases.end(lid, /*completed=*/true);
            s_.leases.markCompleted(lid);
            drop(out[i], "lease expired or revoked while decoding: result dropped");
            continue;
        }
        Job& j = *jp;
        // The region of a job without filter facts may have been fixed by a result merged
        // meanwhile.
        if (r.bad.empty() && !r.want.region) {
            if (auto reg = j.hasBuffer() ? j.merged.regionOf(r.want.tile) : std::nullopt;
                reg && !(*reg == r.tile.region))
                r.bad = checkDataWindow(j.contract(r.unit), r.tile.region);
        }
        if (!r.bad.empty()) {
            s_.leases.end(lid, /*completed=*/true);
            noteLog(unitLogs, j, r.unit, workerId, in[i], /*failed=*/true);
            sched_.failUnit(j, r.unit, workerId, "bad tile result: " + r.bad);
            drop(out[i], r.bad);
            continue;
        }
        if (s_.storage.failing()) {
            out[i].status = Status(
                StatusCode::UNAVAILABLE,
                fmt::format("the coordinator cannot record results now: {}", s_.storage.message()));
            continue;
        }
        if (farm::isTerminal(j.rec.state) || !j.units.beginMerge(r.unit)) {
            s_.leases.end(lid, /*completed=*/true);
            ++j.rec.duplicates;
            drop(out[i], "unit already merged: dropped");
            continue;
        }
        // The lease ends once the record is durable (mergeResults): should the append or the
        // sync fail, the worker still holds it and sends the same result again.
        j.inflight[r.unit] = &bytes;
        r.journal = j.journal;
        try {
            r.ticket = r.journal->append(r.unit, bytes, r.crc);
        } catch (const std::exception& e) {
            r.ioError = e.what();
        }
        if (r.ioError.empty() && r.ticket == 0) r.ioError = "the journal gave no ticket";
    }
}

void Merger::syncJournals(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work) {
    // The last ticket of each journal covers the call's earlier records in it.
    std::map<Journal*, uint64_t> last;
    for (const Incoming& r : work)
        if (r.ticket) last[r.journal.get()] = std::max(last[r.journal.get()], r.ticket);
    if (last.empty()) return;
    std::map<Journal*, std::string> failed;
    lk.unlock();
    for (auto& [journal, ticket] : last) {
        try {
            journal->sync(ticket);
        } catch (const std::exception& e) {
            failed[journal] = e.what();
        }
    }
    lk.lock();
    for (Incoming& r : work)
        if (r.ticket)
            if (auto f = failed.find(r.journal.get()); f != failed.end()) r.ioError = f->second;
}

std::vector<std::string> Merger::mergeResults(const std::string& workerId,
                                              const std::vector<ResultIn>& in,
                                              std::vector<Incoming>& work,
                                              std::vector<ResultOut>& out, LogsByJob* unitLogs) {
    std::vector<std::string> finishing;
    for (Incoming& r : work) {
        if (!r.ticket && r.ioError.empty()) continue;  // answered by appendResults
        const size_t i = r.index;
        // A job with results in flight is not removed (operations.cpp, state_folder.cpp).
        Job& j = *s_.jobs.find(r.jobId);
        j.inflight.erase(r.unit);
        const std::string& lid = *in[i].leaseId;
        if (!r.ioError.empty()) {
            s_.storage.failed("recording a result of " + j.rec.id, r.ioError);
            if (s_.leases.find(lid) && !farm::isTerminal(j.rec.state)) {
                j.units.resumeLease(r.unit);  // the worker resends it
            } else {
                j.units.abortMerge(r.unit, /*requeue=*/!farm::isTerminal(j.rec.state));
                s_.workCv.notify_all();
            }
            out[i].status =
                Status(StatusCode::UNAVAILABLE,
                       fmt::format("the coordinator cannot record the result: {}", r.ioError));
            continue;
        }
        s_.storage.succeeded();
        s_.leases.end(lid, /*completed=*/true);
        s_.leases.markCompleted(lid);  // also if it expired during the sync
        if (farm::isTerminal(j.rec.state)) {
            ++j.rec.duplicates;
            drop(out[i], "the job ended while the result was being recorded: dropped");
            continue;
        }
        if (mergeRecorded(j, r, workerId, in[i], out[i], unitLogs)) finishing.push_back(j.rec.id);
    }
    return finishing;
}

bool Merger::mergeRecorded(Job& j, const Incoming& r, const std::string& workerId,
                           const ResultIn& in, ResultOut& out, LogsByJob* unitLogs) {
    bool passCompleted = false;
    try {
        passCompleted = mergeTile(j, r.unit, r.tile, workerId);
    } catch (const std::exception& e) {
        // The checks before make this unreachable; should it happen, the job ends with
        // the reason instead of waiting forever for a unit that can never be merged.
        spdlog::error("job={} unit={} event=merge-failed error=\"{}\"", j.rec.id, r.unit, e.what());
        life_.fail(j, fmt::format("unit {} could not be merged: {}", r.unit, e.what()));
        out.note = j.rec.error;
        return false;
    }
    noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/false);
    const double renderSeconds = in.renderSeconds;
    sched_.noteUnitTime(j, r.unit, renderSeconds);
    j.noteRendered(r.unit, s_.workers.nameOf(workerId), renderSeconds);
    // What the unit cost the worker: its CPU seconds, else its wall time on every thread.
    double cpu = in.cpuSeconds;
    if (!(cpu > 0 && std::isfinite(cpu))) {
        const double s = std::isfinite(renderSeconds) ? std::max(0.0, renderSeconds) : 0;
        cpu = s * double(std::max(1, s_.workers.threadsOf(workerId)));
    }
    j.cpuSeconds += std::min(cpu, 1e7);
    const bool last = j.units.drained() && j.inflight.empty();
    if (j.log.due(j.units.done(), passCompleted, last)) logs_.logRow(j);
    ++s_.merges;
    s_.mergeSeconds += std::chrono::duration<double>(Clock::now() - r.start).count();
    spdlog::debug("job={} unit={} worker={} lease={} event=merged done={}/{}", j.rec.id, r.unit,
                  workerId, *in.leaseId, j.units.done(), j.units.size());
    life_.pushEvent(j, v1::EVENT_KIND_UNIT_DONE, "", workerId, int(r.unit));
    out.merged = true;
    if (last) life_.endRender(j);
    return last;
}

bool Merger::mergeTile(Job& j, uint32_t unit, const WeightedTile& tile,
                       const std::string& workerId) {
    // First, as the only step that can throw: a refused tile changes nothing.
    life_.buffer(j).add(tile);
    j.estimates.touched(tile.region);
    const bool passAdvanced = j.units.finishMerge(unit);
    ++j.mergedSinceCheckpoint;
    if (Worker* w = s_.workers.find(workerId)) ++w->done;
    if (j.units.adaptive()) {
        sched_.refine(j, j.units.id(unit).tile);
    } else if (passAdvanced) {
        const double e = j.imageEstimate();
        j.errorEstimate = std::isnan(e) ? -1.0 : e;
        j.estimateReliability = j.imageReliability();
    }
    return passAdvanced;
}

}  // namespace tessera::coord
