// A job's life from submission to its end: admission, the state changes and their events,
// the record in the store, the leases revoked when it ends, the partial image a cancelled or
// failed job keeps and the final image a finished one writes. The other managers change a
// job's state only through here.
#pragma once

#include <grpcpp/support/status.h>

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include "farm_state.h"
#include "fleet.h"
#include "job.h"
#include "job_events.h"
#include "job_log_ops.h"
#include "scheduling.h"
#include "tessera/v1/client.pb.h"

namespace tessera::coord {

class JobLifecycle {
public:
    JobLifecycle(FarmState& s, Fleet& fleet, JobEvents& events, JobLogs& logs)
        : s_(s), fleet_(fleet), events_(events), logs_(logs) {}

    // Every function is called with s.mu held. Those given the lock release it while they
    // do slow work (checks, decoding, files) and hold it again when they return.

    // `client` identifies the submitter for the per-client job limit. The spec is a copy
    // the caller made before it took the lock.
    grpc::Status submit(std::unique_lock<std::mutex>& lk, v1::JobSpec spec, std::string* jobId,
                        const std::string& client);
    grpc::Status cancel(const std::string& id, v1::JobState* state);

    // The merge state a done job kept (final.bin, written when it ended), for an extension:
    // loaded into *out without the lock, and moved to checkpoint.bin so that a restart resumes
    // from it. FAILED_PRECONDITION when the job kept none (it ended before a restart that came
    // before the file was written, or on a version that kept none).
    grpc::Status reopen(std::unique_lock<std::mutex>& lk, const std::string& id,
                        job::JobImage* out);
    // The job's folder once it has ended: a done job keeps final.bin, the rest goes.
    void removeJobFiles(const Job& j);
    // An ended job's files, now or, while a checkpoint or a sync still uses them, by
    // removeLeftFiles (the checkpointer's, every half second) once none does.
    void removeFilesOfEnded(Job& j);
    void removeLeftFiles();

    void setState(Job& j, v1::JobState s, const std::string& message);
    // Ends every lease of the job and fails it with `error`.
    void fail(Job& j, std::string error);
    void pushEvent(Job& j, v1::EventKind kind, const std::string& message,
                   const std::string& worker = "", int unit = -1);
    // The job's record in the store (on failure the job goes on in memory; retried later).
    void persist(Job& j);
    void revokeLeasesOf(Job& j);
    // Whether the job's merge buffers fit beside those of the queued and running jobs.
    grpc::Status admitMemory(uint64_t bytes) const;
    // A journal for the job's merges (at submission and retry); false: the state folder
    // cannot be written, and *error says why.
    bool openJournal(Job& j, grpc::Status* error);
    // The job's merge buffers, allocated at its first merge (a queued job holds none).
    job::JobImage& buffer(Job& j);

    // Writes the partial images of jobs that ended since the last call.
    void writePartials(std::unique_lock<std::mutex>& lk);

    // A job whose every unit is merged: its render time ends, its EXR and PNG are written
    // (finish: under the lock, at a restart; finishUnlocked: without it, one job at a time)
    // and it is done, or it waits for the state folder (finishPending).
    void endRender(Job& j);
    void finish(Job& j);
    void finishUnlocked(const std::string& id);
    // The jobs whose result could not be written, once the state folder works again.
    void retryPendingFinishes(std::unique_lock<std::mutex>& lk);

private:
    struct FinalImage {
        std::filesystem::path exr, png;
        Image image;
        ExrAttributes meta;
    };
    // Checks the spec and builds the job without the lock: its passes and tiles (*sized:
    // fitted to the unit time, from what `sizing` read under the lock), its units, its
    // reference.
    grpc::Status build(v1::JobSpec spec, const UnitSizing& sizing, std::unique_ptr<Job>* out,
                       bool* sized) const;
    // A cancelled or failed job's merge so far goes to results/ and its buffers are freed.
    void keepPartial(Job& j);
    bool beginFinish(Job& j, FinalImage* f);
    static std::string writeFinal(const FinalImage& f);
    // A done job's merge state to final.bin (the lock released while it is written if `lk`).
    void keepFinalState(std::unique_lock<std::mutex>* lk, Job& j);
    void endFinish(Job* j, const FinalImage& f, const std::string& error);

    FarmState& s_;
    Fleet& fleet_;
    JobEvents& events_;
    JobLogs& logs_;
};

}  // namespace tessera::coord
