// Durability (durability.h): checkpoints of running jobs (the format is checkpoint.h) and
// recovery at start, each job resumed from its checkpoint and journals.
#include "durability.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "checkpoint.h"
#include "job_history.h"
#include "job_log_ops.h"
#include "lifecycle.h"
#include "scheduler.h"
#include "tessera/error.h"
#include "tile_check.h"

namespace tessera::coord {

namespace fs = std::filesystem;

namespace {
// The units a checkpoint says it holds (its header), 0 when it has no header. One written
// before the job was extended holds fewer than the job has: the extension appended the rest.
uint32_t unitsOfCheckpoint(const std::string& cp) {
    uint32_t n = 0;
    if (cp.size() >= 12) std::memcpy(&n, &cp[8], 4);
    return n;
}
}  // namespace

Durability::Snapshot Durability::snapshot(Job& j) {
    Snapshot s;
    s.job = &j;
    s.merged.resize(j.units.size());
    for (uint32_t u = 0; u < j.units.size(); ++u) s.merged[u] = j.units[u].state == UnitState::Done;
    s.image = life_.buffer(j);
    // Every record appended so far is merged (the Merger does both in one hold of the lock),
    // so this snapshot holds them all: the new journal carries nothing, and the old files
    // can go once the checkpoint is in place.
    s.obsolete = j.journal->rotate({});
    s.journal = j.journal;
    j.lastCheckpoint = Clock::now();
    j.mergedSinceCheckpoint = 0;
    j.checkpointing = true;
    j.historyUnsaved = true;  // who rendered the units merged so far
    life_.persist(j);
    return s;
}

void Durability::writeCheckpoint(std::unique_lock<std::mutex>& lk, Snapshot& s) {
    Job& j = *s.job;
    const std::filesystem::path dir = s_.jobDir(j.rec.id);
    std::string error;
    size_t bytes = 0;
    lk.unlock();
    try {
        std::string cp;
        {
            const std::string state = s.image.save();
            s.image = job::JobImage();  // before the encoding's copy: one copy at a time
            cp = encodeCheckpoint(s.merged, state);
        }
        bytes = cp.size();
        Journal::writeCheckpoint(dir, cp, s_.opts.fsync);
        // The carried records made durable, then the obsolete journals deleted: without the
        // lock too (a job that ended meanwhile still has its files until below).
        s.journal->retire(s.obsolete);
    } catch (const std::exception& e) {
        error = e.what();
    }
    lk.lock();
    j.checkpointing = false;
    if (!error.empty()) {
        // The old journals stay, so nothing is lost; the next checkpoint tries again.
        spdlog::error("job={} event=checkpoint-failed error=\"{}\"", j.rec.id, error);
        return;
    }
    if (!j.journal && farm::isTerminal(j.rec.state)) life_.removeFilesOfEnded(j);
    spdlog::debug("job={} event=checkpoint bytes={}", j.rec.id, bytes);
}

void Durability::checkpointDue(std::unique_lock<std::mutex>& lk, bool all) {
    std::vector<Snapshot> todo;
    {
        auto now = Clock::now();
        for (auto& [id, jp] : s_.jobs.all()) {
            Job& j = *jp;
            if (farm::isTerminal(j.rec.state) || !j.journal || j.checkpointing ||
                j.mergedSinceCheckpoint == 0)
                continue;
            if (all || now - j.lastCheckpoint >= s_.opts.checkpointEvery ||
                j.journal->bytesSinceRotate() >= s_.opts.checkpointJournalBytes)
                todo.push_back(snapshot(j));
        }
    }
    for (Snapshot& s : todo) writeCheckpoint(lk, s);
}

void Durability::recover() {
    std::vector<JobRecord> recs = s_.store->loadJobs();
    for (JobRecord& r : recs) {
        auto job = std::make_unique<Job>();
        Job& j = *job;
        j.rec = std::move(r);
        j.order = j.rec.seq;
        s_.jobs.sawOrder(j.order);
        try {
            j.units = UnitBook(unitLayoutOf(j.rec.spec), std::numeric_limits<uint64_t>::max());
        } catch (const Error& e) {
            spdlog::error("job={} event=unrecoverable error=\"{}\"", j.rec.id, e.what());
            continue;
        }
        j.renderSeconds = j.rec.renderSeconds;
        j.errorEstimate = j.rec.errorEstimate;
        j.estimateReliability = j.rec.estimateReliability;
        restoreFailures(j);
        if (farm::isTerminal(j.rec.state)) {
            // Listed with its record; its units show what they showed when it ended.
            j.merged = job::JobImage();
            j.renderEnded = true;
            restoreHistory(j, /*ended=*/true);
            s_.jobs.add(std::move(job));
            continue;
        }
        try {
            resume(j);
        } catch (const std::exception& e) {
            j.rec.error = fmt::format("cannot resume after a restart: {}", e.what());
            spdlog::error("job={} event=resume-failed error=\"{}\"", j.rec.id, e.what());
            Job& failed = s_.jobs.add(std::move(job));
            life_.setState(failed, v1::JOB_STATE_FAILED, failed.rec.error);
            continue;
        }
        Job& resumed = s_.jobs.add(std::move(job));
        resumed.holdUnits(resumed.rec.state == v1::JOB_STATE_PAUSED);
        if (resumed.units.drained()) life_.finish(resumed);
    }
}

void Durability::restoreHistory(Job& j, bool ended) {
    std::string history = std::move(j.rec.history);
    j.rec.history.clear();
    if (history.empty()) {
        // Recorded by a version that kept no history: a done job's units were all merged.
        if (ended && j.rec.state == v1::JOB_STATE_DONE && !j.units.adaptive()) {
            const std::vector<uint8_t> all(j.units.size(), 1);
            j.units.restoreEnded(all, {}, {}, {});
        }
        return;
    }
    if (std::string bad = applyJobHistory(history, ended, &j); !bad.empty())
        spdlog::warn("job={} event=history-discarded error=\"{}\": its units are listed without it",
                     j.rec.id, bad);
}

void Durability::restoreFailures(Job& j) {
    for (auto& [u, bytes] : s_.store->loadUnitFailures(j.rec.id)) {
        std::vector<v1::UnitAttempt> attempts;
        if (u < j.units.size() && decodeUnitFailures(bytes, &attempts) && !attempts.empty())
            j.failures[u] = std::move(attempts);
    }
}

void Durability::resume(Job& j) {
    const fs::path dir = s_.jobDir(j.rec.id);
    const uint32_t n = uint32_t(j.units.size());
    uint32_t fromCheckpoint = 0;
    std::string cp = Journal::readCheckpoint(dir);
    if (!cp.empty()) {
        // A checkpoint that is not intact is not used: its units are rendered again (the
        // journals it covered are gone), never merged from damaged bytes.
        Checkpoint c;
        const uint32_t held = unitsOfCheckpoint(cp);
        std::string bad = decodeCheckpoint(cp, held > 0 && held < n ? held : n, &c);
        if (bad.empty()) {
            try {
                j.merged.load(std::string(c.estimator));
                if (j.merged.width() != j.rec.spec.width() ||
                    j.merged.height() != j.rec.spec.height())
                    bad = "it is of another image size";
            } catch (const Error& e) {
                bad = e.what();
            }
        }
        if (bad.empty()) {
            for (uint32_t u = 0; u < c.merged.size(); ++u)
                if (c.merged[u]) {
                    j.units.markMerged(u);
                    ++fromCheckpoint;
                }
        } else {
            j.merged = job::JobImage();
            spdlog::warn(
                "job={} event=checkpoint-discarded file={} error=\"{}\": the units it "
                "held are rendered again",
                j.rec.id, (dir / "checkpoint.bin").string(), bad);
        }
    }
    uint32_t replayed = 0, skipped = 0;
    const Journal::ReplayStats replay = Journal::replay(dir, [&](uint32_t u, std::string bytes) {
        if (u >= n || j.units[u].state == UnitState::Done) {
            ++skipped;  // also the carried copies of records the checkpoint already holds
            return;
        }
        WeightedTile t;
        if (std::string bad = decodeResult(j.contract(u), bytes, &t); !bad.empty()) {
            spdlog::warn("job={} unit={} event=journal-record-dropped error=\"{}\"", j.rec.id, u,
                         bad);
            return;
        }
        life_.buffer(j).add(t);
        j.units.markMerged(u);
        ++replayed;
        spdlog::debug("job={} unit={} event=replayed", j.rec.id, u);
    });
    for (auto& [u, a] : s_.store->loadUnitAttempts(j.rec.id))
        if (u < n) j.units.setAttempts(u, a);
    j.units.rebuildAfterRecovery();
    // Its guide is not kept: training runs again and learns the same one.
    if (!j.units.drained()) j.startTraining();
    restoreHistory(j, /*ended=*/false);
    if (!j.units.adaptive()) {
        if (j.units.passesDone() >= 2) {
            const double e = j.imageEstimate();
            j.errorEstimate = std::isnan(e) ? -1.0 : e;
            j.estimateReliability = j.imageReliability();
        }
    } else {
        for (uint32_t t = 0; t < j.units.tileCount(); ++t) {
            const Rect& r = j.units.tiles()[t];
            const ErrorEstimator::RegionEstimate e = j.merged.regionEstimate(r);
            j.units.setTileError(t, e.relMSE,
                                 e.reliability() == ErrorEstimator::Reliability::Reliable);
        }
        sched_.scheduleRefinement(j);
    }
    j.journal = std::make_shared<Journal>(dir, s_.opts.fsync);
    if (s_.opts.syncFunction) j.journal->setSyncFunctionForTesting(s_.opts.syncFunction);
    logs_.openLog(j);
    logs_.reloadReference(j);
    j.mergedSinceCheckpoint = replayed;  // folds the replayed journals at the next checkpoint
    j.lastCheckpoint = Clock::now() - s_.opts.checkpointEvery;
    // The job's time goes on from the later of its record and its log (the record is
    // saved less often), so that the log's seconds never go back.
    const double ranFor =
        std::max(j.rec.renderSeconds, j.log.rows().empty() ? 0.0 : j.log.rows().back().seconds);
    j.startedSteady = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(ranFor));
    spdlog::info(
        "job={} event=resumed state={} merged={} from_checkpoint={} replayed={} "
        "skipped={} torn={} damaged={} pending={}",
        j.rec.id, farm::stateName(j.rec.state), j.units.done(), fromCheckpoint, replayed, skipped,
        replay.tornTails, replay.damaged, j.units.pendingCount());
    // A torn tail is what a crash leaves (that record was never acknowledged); damage before
    // intact records means acknowledged merges were lost and are rendered again.
    if (replay.damaged > 0)
        spdlog::warn(
            "job={} event=journal-damaged stretches={} bytes_skipped={}: the merges "
            "recorded there are lost; {} units of the job are rendered again",
            j.rec.id, replay.damaged, replay.bytesSkipped, j.units.pendingCount());
    life_.pushEvent(j, v1::EVENT_KIND_STATE, "resumed after a coordinator restart");
}

}  // namespace tessera::coord
