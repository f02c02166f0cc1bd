// The merger (merger.h): a returned tile is checked against its lease's contract and decoded
// before the farm's lock is taken, appended to the job's journal and merged under it, and
// synced after it (group commit); a job whose units are all in writes its result.
#include "merger.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <new>
#include <optional>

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

// A result of the call that needs the farm's lock.
struct Merger::Incoming {
    enum class Kind {
        Result,   // a tile for an active lease
        Failure,  // an error for an active lease
        Late,     // for a lease that expired or was revoked
        Resend,   // a merged result sent again because its sync failed
    };
    Kind kind = Kind::Result;
    size_t index = 0;  // into the call's results
    std::string jobId;
    uint32_t unit = 0;
    TileContract want;       // from the lease
    uint32_t mergedCrc = 0;  // Resend: the checksum of the result that was merged
    Clock::time_point start{};
    WeightedTile tile;
    std::string bad;  // why the tile is refused; empty: sound
    uint32_t crc = 0;
    // Set once its record is appended: synced after the lock, then the job's count of
    // calls syncing is lowered.
    std::shared_ptr<Journal> journal;
    std::shared_ptr<std::atomic<uint32_t>> syncing;
    uint64_t ticket = 0;
    bool merged = false;  // in the job's buffer: merged for its worker once durable
};

namespace {

Status cannotRecord(const std::string& why) {
    return Status(StatusCode::UNAVAILABLE,
                  fmt::format("the coordinator cannot record results now: {}", why));
}

}  // namespace

Status Merger::complete(const v1::CompleteWorkRequest& req, v1::CompleteWorkReply* out) {
    if (req.release_lease_ids_size() > int(kMaxLeasesPerWorker))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a result gives back at most {} leases, not {}",
                                  kMaxLeasesPerWorker, req.release_lease_ids_size()));
    if (req.more_results_size() >= int(kMaxResultsPerCall))
        return Status(StatusCode::INVALID_ARGUMENT,
                      fmt::format("a call carries at most {} results, not {}", kMaxResultsPerCall,
                                  req.more_results_size() + 1));
    // First, so that the leases it renews are the worker's others, not those ended below.
    if (req.has_heartbeat())
        if (Status st =
                sched_.heartbeat(req.worker_id(), req.heartbeat(), out->mutable_heartbeat());
            !st.ok())
            return st;
    std::vector<ResultIn> in;
    in.reserve(size_t(req.more_results_size()) + 1);
    in.push_back({&req.lease_id(), req.has_tile_exr() ? &req.tile_exr() : nullptr,
                  req.has_error() ? &req.error() : nullptr, req.render_seconds(), req.cpu_seconds(),
                  &req.unit_log(), req.has_guide_stats() ? &req.guide_stats() : nullptr});
    for (const v1::UnitResult& r : req.more_results())
        in.push_back({&r.lease_id(), r.has_tile_exr() ? &r.tile_exr() : nullptr,
                      r.has_error() ? &r.error() : nullptr, r.render_seconds(), r.cpu_seconds(),
                      &r.unit_log(), r.has_guide_stats() ? &r.guide_stats() : nullptr});
    std::vector<ResultOut> res(in.size());
    std::vector<Incoming> work = lookUp(req.worker_id(), in, res);
    // Decoding and checking every value is the expensive part: before the lock.
    decode(in, work);
    After after;
    if (!work.empty() || req.want_units() > 0 || !req.release_lease_ids().empty()) {
        std::unique_lock<std::mutex> lk(s_.mu);
        after = settle(lk, req, in, work, res, out);
    }
    sync(in, work, res);
    // The final images are written without the lock: at 4K their encoding takes seconds,
    // which every call would otherwise wait for. Likewise a large guide's learning.
    for (const std::string& id : after.finishing) life_.finishUnlocked(id);
    for (const std::string& id : after.learning) learnUnlocked(id);

    // One result: its refusal is the call's, as for workers that send one at a time.
    const bool batch = !req.more_results().empty();
    if (!batch && !res[0].status.ok()) {
        // Units granted before the sync failed would be lost with the reply: back they go.
        if (out->next().has_work()) {
            google::protobuf::RepeatedPtrField<std::string> granted;
            granted.Add()->assign(out->next().lease_id());
            for (const v1::LeasedUnit& m : out->next().more()) granted.Add()->assign(m.lease_id());
            const std::lock_guard<std::mutex> g(s_.mu);
            sched_.release(req.worker_id(), granted);
        }
        return res[0].status;
    }
    out->set_merged(res[0].merged);
    out->set_note(res[0].status.ok() ? res[0].note : res[0].status.error_message());
    if (batch)
        for (const ResultOut& r : res) {
            v1::UnitOutcome* o = out->add_outcomes();
            o->set_merged(r.merged);
            o->set_code(int32_t(r.status.error_code()));
            o->set_note(r.status.ok() ? r.note : r.status.error_message());
        }
    return Status::OK;
}

void Merger::drop(ResultOut& o, std::string note) {
    o.merged = false;
    o.note = std::move(note);
}

void Merger::noteLog(LogsByJob* logs, const Job& j, uint32_t unit, const std::string& workerId,
                     const ResultIn& r, bool failed) const {
    if (!r.unitLog || r.unitLog->empty()) return;  // a worker that sends none
    UnitLogEntry& e = (*logs)[j.rec.id].emplace_back();
    e.unit = unit;
    const int attempts = !GuideTraining::isTrainingUnit(unit) ? j.units[unit].attempts
                         : j.training                         ? j.training->attempts(unit)
                                                              : 0;
    e.attempt = uint32_t(std::max(0, attempts)) + 1;
    e.failed = failed;
    e.timeUnix = farm::nowUnix();
    e.worker = fleet_.nameOf(workerId);
    // Cut before it is kept (UnitLogs::record): the whole of a hostile worker's text is
    // never copied.
    e.text = UnitLogs::bounded(*r.unitLog, &e.cut);
}

std::vector<Merger::Incoming> Merger::lookUp(const std::string& workerId,
                                             const std::vector<ResultIn>& in,
                                             std::vector<ResultOut>& out) {
    std::vector<Incoming> work;
    fleet_.touch(workerId);
    fleet_.read([&](const WorkerRegistry&, const LeaseTable& leases) {
        for (size_t i = 0; i < in.size(); ++i) {
            const std::string& lid = *in[i].leaseId;
            const auto a = leases.active().find(lid);
            const Lease* active = a == leases.active().end() ? nullptr : &a->second;
            const LeaseTable::Ended* ended = active ? nullptr : leases.ended(lid);
            if (!active && !ended) {
                out[i].status = Status(StatusCode::NOT_FOUND,
                                       fmt::format("unknown lease '{}'", lid.substr(0, 64)));
                continue;
            }
            // Only the worker the lease was handed to may complete or fail it: anything else
            // would let one worker void another's work.
            if ((active ? active->workerId : ended->workerId) != workerId) {
                out[i].status = Status(StatusCode::PERMISSION_DENIED,
                                       fmt::format("lease {} was not handed to worker '{}'", lid,
                                                   workerId.substr(0, 64)));
                continue;
            }
            Incoming r;
            r.index = i;
            if (active) {
                r.kind = in[i].hasResult() ? Incoming::Kind::Result : Incoming::Kind::Failure;
                r.jobId = active->jobId;
                r.unit = active->unit;
                r.want = active->contract;
            } else if (!ended->completed) {
                r.kind = Incoming::Kind::Late;
                r.jobId = ended->jobId;
            } else if (!ended->durable && in[i].tileExr) {
                r.kind = Incoming::Kind::Resend;
                r.jobId = ended->jobId;
                r.unit = ended->unit;
                r.mergedCrc = ended->crc;
            } else {
                drop(out[i], "lease already completed");
                continue;
            }
            work.push_back(std::move(r));
        }
    });
    return work;
}

void Merger::decode(const std::vector<ResultIn>& in, std::vector<Incoming>& work) {
    for (Incoming& r : work) {
        r.start = Clock::now();
        if (r.kind == Incoming::Kind::Result && GuideTraining::isTrainingUnit(r.unit)) {
            // Statistics are checked against the iteration's, under the lock.
            continue;
        } else if (r.kind == Incoming::Kind::Result && !in[r.index].tileExr) {
            r.bad = "guide statistics came for an image unit, whose result is a tile";
        } else if (r.kind == Incoming::Kind::Result) {
            const std::string& bytes = *in[r.index].tileExr;
            r.bad = decodeResult(r.want, bytes, &r.tile);
            if (r.bad.empty()) r.crc = Journal::checksum(bytes);
        } else if (r.kind == Incoming::Kind::Resend) {
            r.crc = Journal::checksum(*in[r.index].tileExr);
        }
    }
}

Merger::After Merger::settle(std::unique_lock<std::mutex>& lk, const v1::CompleteWorkRequest& req,
                             const std::vector<ResultIn>& in, std::vector<Incoming>& work,
                             std::vector<ResultOut>& out, v1::CompleteWorkReply* reply) {
    const std::string& workerId = req.worker_id();
    ensureBuffers(lk, work);
    After after;
    LogsByJob unitLogs;
    for (Incoming& r : work) {
        if (r.kind == Incoming::Kind::Resend)
            settleResend(in[r.index], r, out[r.index]);
        else
            settleOne(workerId, in[r.index], r, out[r.index], &unitLogs, &after);
    }
    // Under the lock, so that a job deleted meanwhile gets no file again; small appends, not
    // synced.
    for (auto& [jobId, entries] : unitLogs)
        if (s_.jobs.find(jobId)) unitLogs_.record(jobId, std::move(entries));
    const bool batch = !req.more_results().empty();
    if (!batch && !out[0].status.ok()) return after;
    // After the results are settled, so that the next units are chosen knowing them (a
    // failure counts against the worker before it gets more of the job).
    sched_.release(workerId, req.release_lease_ids());
    if (req.want_units() > 0 && fleet_.has(workerId) && !s_.storage.failing() && !s_.stopping)
        sched_.grant(workerId, req.want_units(), reply->mutable_next());
    return after;
}

void Merger::ensureBuffers(std::unique_lock<std::mutex>& lk, std::vector<Incoming>& work) {
    // One call allocates a job's buffers; the results that arrive meanwhile wait for them
    // instead of each allocating (a fleet's first wave would otherwise hold one per worker).
    std::vector<std::pair<std::string, job::JobImage>> mine;
    std::vector<std::pair<int, int>> sizes;
    for (const Incoming& r : work) {
        if (r.kind != Incoming::Kind::Result || !r.bad.empty() ||
            GuideTraining::isTrainingUnit(r.unit))
            continue;
        Job* j = s_.jobs.find(r.jobId);
        if (!j || j->hasBuffer() || j->allocatingBuffer || farm::isTerminal(j->rec.state)) continue;
        j->allocatingBuffer = true;
        mine.emplace_back(r.jobId, job::JobImage());
        sizes.emplace_back(r.want.imageWidth, r.want.imageHeight);
    }
    if (!mine.empty()) {
        // 136 bytes a pixel: seconds for a large image, which no other call waits for.
        lk.unlock();
        for (size_t i = 0; i < mine.size(); ++i) {
            try {
                mine[i].second.reset(sizes[i].first, sizes[i].second);
            } catch (const std::bad_alloc&) {
                // The merge allocates again under the lock and, should that fail too, fails
                // the job with why.
                mine[i].second = job::JobImage();
            }
        }
        lk.lock();
        for (auto& [id, fresh] : mine)
            if (Job* j = s_.jobs.find(id)) {
                if (!j->hasBuffer() && fresh.width() > 0 && !farm::isTerminal(j->rec.state))
                    j->merged = std::move(fresh);
                j->allocatingBuffer = false;
            }
        s_.bufferCv.notify_all();
    }
    for (const Incoming& r : work) {
        if (r.kind != Incoming::Kind::Result) continue;
        s_.bufferCv.wait(lk, [&] {
            Job* jp = s_.jobs.find(r.jobId);
            return !jp || !jp->allocatingBuffer || s_.stopping;
        });
    }
}

void Merger::settleOne(const std::string& workerId, const ResultIn& in, Incoming& r, ResultOut& out,
                       LogsByJob* unitLogs, After* after) {
    const std::string& lid = *in.leaseId;
    Job* jp = s_.jobs.find(r.jobId);
    // Expired or revoked before the call, or since it was looked up (a cancel, the reaper).
    if (r.kind == Incoming::Kind::Late || !jp || !fleet_.active(lid)) {
        if (jp && in.hasResult()) ++jp->rec.duplicates;
        spdlog::info("job={} worker={} lease={} event=late-result dropped", r.jobId, workerId, lid);
        fleet_.endCompleted(lid);
        drop(out, r.kind == Incoming::Kind::Late
                      ? "lease expired or revoked: result dropped"
                      : "lease expired or revoked while decoding: result dropped");
        return;
    }
    Job& j = *jp;
    if (r.kind == Incoming::Kind::Failure) {
        fleet_.end(lid, /*completed=*/true);
        // Cut on a character boundary: listings and records carry it as UTF-8.
        const std::string msg = in.error ? farm::boundedText(*in.error, kMaxMessageTextBytes)
                                         : "the worker sent no result";
        noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/true);
        sched_.failUnit(j, r.unit, workerId, msg);
        drop(out, "failure recorded");
        return;
    }
    if (GuideTraining::isTrainingUnit(r.unit)) {
        settleTraining(j, workerId, in, r, out, unitLogs, after);
        return;
    }
    if (in.tileExr) s_.tileBytes += in.tileExr->size();
    // The region of a job without filter facts may have been fixed by a result merged after
    // the lease was granted.
    if (r.bad.empty() && !r.want.region) {
        if (auto reg = j.hasBuffer() ? j.merged.regionOf(r.want.tile) : std::nullopt;
            reg && !(*reg == r.tile.region))
            r.bad = checkDataWindow(j.contract(r.unit), r.tile.region);
    }
    if (!r.bad.empty()) {
        fleet_.end(lid, /*completed=*/true);
        noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/true);
        sched_.failUnit(j, r.unit, workerId, "bad tile result: " + r.bad);
        drop(out, r.bad);
        return;
    }
    // Nothing can be made durable now: the lease stays, the worker retries later.
    if (s_.storage.failing()) {
        out.status = cannotRecord(s_.storage.message());
        return;
    }
    if (farm::isTerminal(j.rec.state) || !j.units.beginMerge(r.unit)) {
        fleet_.end(lid, /*completed=*/true);
        ++j.rec.duplicates;
        drop(out, "unit already merged: dropped");
        return;
    }
    if (mergeResult(j, workerId, in, r, out, unitLogs)) after->finishing.push_back(j.rec.id);
}

void Merger::settleTraining(Job& j, const std::string& workerId, const ResultIn& in, Incoming& r,
                            ResultOut& out, LogsByJob* unitLogs, After* after) {
    const std::string& lid = *in.leaseId;
    fleet_.end(lid, /*completed=*/true);
    if (farm::isTerminal(j.rec.state) || !j.training) {
        drop(out, "the job ended: result dropped");
        return;
    }
    if (!in.guideStats) {
        noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/true);
        sched_.failUnit(j, r.unit, workerId,
                        "bad training result: a tile came for a training unit, whose result is "
                        "its guide statistics");
        drop(out, "a training unit's result is its guide statistics, not a tile");
        return;
    }
    std::string why;
    bool complete = false;
    switch (j.training->accept(r.unit, *in.guideStats, &why, &complete)) {
        case GuideTraining::Outcome::Duplicate:
            ++j.rec.duplicates;
            drop(out, "unit already merged, or its iteration is over: dropped");
            return;
        case GuideTraining::Outcome::Refused:
            noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/true);
            sched_.failUnit(j, r.unit, workerId, "bad guide statistics: " + why);
            drop(out, why);
            return;
        case GuideTraining::Outcome::Taken: break;
    }
    // Statistics are not journaled (a restart trains again): merged for the worker at once.
    out.merged = true;
    noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/false);
    fleet_.noteDone(workerId);
    double cpu = in.cpuSeconds;
    if (!(cpu > 0 && std::isfinite(cpu)))
        cpu = (std::isfinite(in.renderSeconds) ? std::max(0.0, in.renderSeconds) : 0) *
              double(std::max(1, fleet_.threadsOf(workerId)));
    cpu = std::min(cpu, 1e7);
    j.cpuSeconds += cpu;
    j.training->cpuSeconds += cpu;
    if (complete) after->learning.push_back(j.rec.id);
}

void Merger::learnUnlocked(const std::string& id) {
    std::optional<GuideTraining::Learning> task;
    {
        const std::lock_guard<std::mutex> g(s_.mu);
        Job* j = s_.jobs.find(id);
        if (j && j->training && !farm::isTerminal(j->rec.state))
            task = j->training->beginLearning();
    }
    if (!task) return;
    const auto t0 = Clock::now();
    GuideTraining::Learnt learnt;
    std::string error;
    try {
        learnt = GuideTraining::learnGuide(*task);
    } catch (const std::exception& e) {
        error = e.what();
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    const std::lock_guard<std::mutex> g(s_.mu);
    Job* j = s_.jobs.find(id);
    if (!j || !j->training || farm::isTerminal(j->rec.state)) return;
    if (!error.empty()) {
        life_.fail(*j, fmt::format("the guide of training iteration {} could not be learnt: {}",
                                   task->iteration, error));
        return;
    }
    const bool kept = learnt.kept;
    const double gain = learnt.gain;
    if (!j->training->install(*task, std::move(learnt))) return;
    const GuideTraining& t = *j->training;
    if (!kept)
        spdlog::info(
            "job={} event=guide-left-out iteration={}/{} gain={:.4f} job_seconds={:.3f}: the "
            "guide did not pay, the image renders without it",
            id, t.iterationsDone(), t.iterations(), gain, j->seconds());
    else
        spdlog::info(
            "job={} event=guide-learnt iteration={}/{} guide_bytes={} statistics_bytes={} "
            "job_seconds={:.3f} seconds={:.3f}",
            id, t.iterationsDone(), t.iterations(), t.guideBytes(), t.statsBytes(), j->seconds(),
            seconds);
    endStaleTrainingLeases(*j);
    if (t.done()) {
        j->training->seconds = j->seconds();
        logs_.openLog(*j);
    }
    // The next iteration's units, or the image's.
    s_.workCv.notify_all();
}

void Merger::endStaleTrainingLeases(const Job& j) {
    const std::vector<Lease> ended = fleet_.endIf([&](const Lease& l) {
        return l.jobId == j.rec.id && GuideTraining::isTrainingUnit(l.unit) &&
               !j.training->current(l.unit);
    });
    for (const Lease& l : ended)
        spdlog::info("job={} unit={} worker={} lease={} event=revoked reason=iteration-learnt",
                     l.jobId, l.unit, l.workerId, l.id);
}

void Merger::settleResend(const ResultIn& in, Incoming& r, ResultOut& out) {
    Job* j = s_.jobs.find(r.jobId);
    if (!j || r.crc != r.mergedCrc) {
        // Another result than the one merged: the merged one stands.
        drop(out, "lease already completed");
        return;
    }
    if (j->rec.state == v1::JOB_STATE_DONE) {
        // Its final image holds the unit, and is on disk.
        out.merged = true;
        fleet_.markDurable({*in.leaseId});
        return;
    }
    if (farm::isTerminal(j->rec.state)) {
        drop(out, "the job ended: result dropped");
        return;
    }
    if (s_.storage.failing()) {
        out.status = cannotRecord(s_.storage.message());
        return;
    }
    // Its final image is being written (or waits for the disk): it holds the unit once
    // written, which a later try is told.
    if (j->units.drained()) {
        out.status = cannotRecord("the job's result is being written");
        return;
    }
    try {
        r.ticket = j->journal->append(r.unit, *in.tileExr, r.crc);
    } catch (const std::exception& e) {
        s_.storage.failed("recording a result of " + j->rec.id, e.what());
        out.status = cannotRecord(e.what());
        return;
    }
    r.journal = j->journal;
    r.syncing = j->syncing;
    ++*r.syncing;
    r.merged = true;
}

bool Merger::mergeResult(Job& j, const std::string& workerId, const ResultIn& in, Incoming& r,
                         ResultOut& out, LogsByJob* unitLogs) {
    // Appended and merged in one hold of the lock: a checkpoint, which takes it, finds every
    // appended record's unit merged, so that its buffer holds what the journals it makes
    // obsolete held. The worker is told once the record is synced (sync()).
    std::string ioError;
    try {
        r.ticket = j.journal->append(r.unit, *in.tileExr, r.crc);
    } catch (const std::exception& e) {
        ioError = e.what();
    }
    if (ioError.empty() && r.ticket == 0) ioError = "the journal gave no ticket";
    if (!ioError.empty()) {
        s_.storage.failed("recording a result of " + j.rec.id, ioError);
        j.units.resumeLease(r.unit);  // the worker resends it
        out.status = Status(StatusCode::UNAVAILABLE,
                            fmt::format("the coordinator cannot record the result: {}", ioError));
        return false;
    }
    r.journal = j.journal;
    r.syncing = j.syncing;
    ++*r.syncing;
    fleet_.endMerged(*in.leaseId, r.crc);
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
    r.merged = true;
    noteLog(unitLogs, j, r.unit, workerId, in, /*failed=*/false);
    const double renderSeconds = in.renderSeconds;
    sched_.noteUnitTime(j, r.unit, renderSeconds);
    j.noteRendered(r.unit, fleet_.nameOf(workerId), renderSeconds);
    // What the unit cost the worker: its CPU seconds, else its wall time on every thread.
    double cpu = in.cpuSeconds;
    if (!(cpu > 0 && std::isfinite(cpu))) {
        const double s = std::isfinite(renderSeconds) ? std::max(0.0, renderSeconds) : 0;
        cpu = s * double(std::max(1, fleet_.threadsOf(workerId)));
    }
    j.cpuSeconds += std::min(cpu, 1e7);
    const bool last = j.units.drained();
    if (j.log.due(j.units.done(), passCompleted, last)) logs_.logRow(j);
    ++s_.merges;
    s_.mergeSeconds += std::chrono::duration<double>(Clock::now() - r.start).count();
    spdlog::debug("job={} unit={} worker={} lease={} event=merged done={}/{}", j.rec.id, r.unit,
                  workerId, *in.leaseId, j.units.done(), j.units.size());
    life_.pushEvent(j, v1::EVENT_KIND_UNIT_DONE, "", workerId, int(r.unit));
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
    fleet_.noteDone(workerId);
    if (j.units.adaptive()) {
        sched_.refine(j, j.units.id(unit).tile);
    } else if (passAdvanced) {
        const double e = j.imageEstimate();
        j.errorEstimate = std::isnan(e) ? -1.0 : e;
        j.estimateReliability = j.imageReliability();
    }
    return passAdvanced;
}

void Merger::sync(const std::vector<ResultIn>& in, std::vector<Incoming>& work,
                  std::vector<ResultOut>& out) {
    // The last ticket of each journal covers the call's earlier records in it.
    std::map<Journal*, uint64_t> last;
    for (const Incoming& r : work)
        if (r.ticket) last[r.journal.get()] = std::max(last[r.journal.get()], r.ticket);
    if (last.empty()) return;
    std::map<Journal*, std::string> failed;
    for (auto& [journal, ticket] : last) {
        try {
            journal->sync(ticket);
        } catch (const std::exception& e) {
            failed[journal] = e.what();
        }
    }
    std::vector<std::string> durable;
    for (Incoming& r : work) {
        if (!r.ticket) continue;
        if (auto f = failed.find(r.journal.get()); f != failed.end()) {
            // Merged, not durable: the worker sends it again (settleResend), and a checkpoint
            // makes it durable meanwhile.
            s_.storage.failed("recording a result of " + r.jobId, f->second);
            out[r.index].status =
                Status(StatusCode::UNAVAILABLE,
                       fmt::format("the coordinator cannot record the result: {}", f->second));
        } else if (r.merged) {
            out[r.index].merged = true;
            durable.push_back(*in[r.index].leaseId);
            // What its worker is told: merged and on disk (a crash before this line loses the
            // merge, and the unit is rendered again).
            spdlog::debug("job={} unit={} lease={} event=durable", r.jobId, r.unit,
                          *in[r.index].leaseId);
        }
        --*r.syncing;
    }
    if (failed.size() < last.size()) s_.storage.succeeded();
    fleet_.markDurable(durable);
}

}  // namespace tessera::coord
