// The durable record of a running job's merges: an append-only journal of the tiles as the
// workers sent them, and a checkpoint of the accumulation buffer together with the set of
// units it holds. A unit is acknowledged to its worker only once its journal record is on
// disk, so after a crash
//     checkpoint  +  every journal record of a unit the checkpoint lacks
// is exactly the set of acknowledged merges: none lost, none merged twice.
//
// Files in the job's folder: checkpoint.bin (written to a temporary file, fsynced, renamed),
// journal-<generation>.bin. A checkpoint starts a new journal generation, which can carry
// over records its buffer lacks (the coordinator has none: it appends and merges a result
// in one hold of its lock), so the older journals can be deleted once the checkpoint is
// durable. Replaying tolerates a torn last record
// (a crash mid-append: that unit was never acknowledged) and skips a damaged record in the
// middle (a bad disk block) by searching for the next intact one, so that the records after
// it, which were acknowledged, still count.
//
// append() only queues a record in memory: the caller holds the coordinator's lock then, and
// a write() can block for as long as the disk is busy (writeback of the file's last page,
// dirty-page throttling). sync() writes what is queued and fdatasyncs it, outside that lock.
//
// A failed write or sync does not end the journal: the next append opens a new generation
// (the failed record may be half on disk, and Linux forgets the pages of a failed sync), so
// merges go on as soon as the disk takes writes again.
#pragma once

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace tessera::coord {

class Journal {
public:
    // Opens a new generation after the highest one present in `dir` (created if needed).
    explicit Journal(std::filesystem::path dir, bool fsync = true);
    ~Journal();

    // The payload checksum append() stores; callers may compute it before taking their locks.
    static uint32_t checksum(const std::string& tileExr);
    static uint32_t checksum(const char* data, size_t size);
    // Queues one record (a copy of it: nothing is written yet) and returns its ticket for
    // sync(). Records reach the file whole and in ticket order; thread-safe.
    uint64_t append(uint32_t unit, const std::string& tileExr);
    uint64_t append(uint32_t unit, const std::string& tileExr, uint32_t crc);
    // Returns once the record of `ticket` (and every earlier one) is durable. Group commit:
    // one caller at a time writes every record queued when it starts and runs fdatasync;
    // callers arriving meanwhile wait for it and, if it did not cover them, one of them runs
    // the next. So N concurrent callers share about two writes and syncs instead of queueing
    // N. While callers come more often than every 3 ms (a decayed mean), the one that starts
    // a sync waits 3 ms for more of them first: each sync costs the coordinator about as much
    // CPU however few records it covers. Throws
    // tessera::Error if the write or sync that covered `ticket` failed (the record may not be
    // on disk). Without fsync, records are written and not synced.
    void sync(uint64_t ticket);
    // Every record appended so far.
    void sync();
    uint64_t syncs() const;        // fdatasync calls of this journal so far (for tests)
    static uint64_t totalSyncs();  // of every journal of this process (for benchmarks)
    // Tests: what sync() calls instead of fdatasync (returns 0 or sets errno and returns -1).
    void setSyncFunctionForTesting(int (*fn)(int fd)) { syncFn_ = fn; }

    // Starts a new generation holding copies of `carry` (records still needed after the
    // checkpoint being taken) and returns the files the checkpoint makes obsolete. Does no
    // I/O but listing the folder: the new file is created by the next sync. Records appended
    // to the old generation but not yet synced are covered by a later sync() only through
    // their copies in `carry`: the caller must carry every record not yet merged.
    std::vector<std::filesystem::path> rotate(
        const std::vector<std::pair<uint32_t, const std::string*>>& carry);
    // The new generation's copies on disk, then the obsolete files deleted: call after the
    // checkpoint that rotate() prepared for has been renamed into place.
    void retire(const std::vector<std::filesystem::path>& obsolete);

    uint64_t bytesSinceRotate() const;

    struct ReplayStats {
        size_t records = 0;         // intact records passed to the callback
        size_t tornTails = 0;       // files ending in a partial record (a crash mid-append)
        size_t damaged = 0;         // damaged stretches followed by intact records
        uint64_t bytesSkipped = 0;  // in damaged stretches and torn tails
        size_t problems() const { return tornTails + damaged; }
    };
    // Every record of every journal in `dir`, oldest generation first.
    static ReplayStats replay(const std::filesystem::path& dir,
                              const std::function<void(uint32_t unit, std::string tileExr)>& fn);

    // The checkpoint: `bytes` replace checkpoint.bin atomically (tmp, fsync, rename, fsync dir).
    static void writeCheckpoint(const std::filesystem::path& dir, const std::string& bytes,
                                bool fsync = true);
    // Empty when there is none.
    static std::string readCheckpoint(const std::filesystem::path& dir);

private:
    struct File;
    // Records queued for one file, in ticket order.
    struct Batch {
        std::shared_ptr<File> file;
        std::string bytes;
    };
    std::shared_ptr<File> fileOf(uint64_t generation) const;  // not opened yet
    void open(File& f) const;
    void queue(uint32_t unit, const std::string& tileExr, uint32_t crc);  // mu_ held
    // Writes the batches to their files, then syncs each file (with `sync`, counted in
    // *syncs); returns the first error, if any, and the files it touched. One caller at a
    // time: the one syncing, or the destructor.
    std::string flush(std::vector<Batch>& batches, std::vector<std::shared_ptr<File>>* files,
                      bool sync, uint64_t* syncs);

    std::filesystem::path dir_;
    bool fsync_;
    // mu_ guards cur_, the queue, the ticket counter and the byte count; it is never held
    // during I/O. A batch's file is the generation current when its records were queued, so
    // that a rotation's carried records go to the new file and nothing else does.
    mutable std::mutex mu_;
    uint64_t generation_ = 0, bytes_ = 0, appended_ = 0;  // bytes_: queued since the rotation

    // The current file cannot take more records: a write or sync of it failed. The next
    // append starts a new generation.
    bool broken_ = false;
    std::shared_ptr<File> cur_;
    std::vector<Batch> queued_;
    // Group commit (syncMu_ never held during I/O).
    mutable std::mutex syncMu_;
    std::condition_variable syncCv_;
    bool syncing_ = false;
    // When sync() was last called, and the decayed mean time between its calls (s).
    std::chrono::steady_clock::time_point lastCall_{};
    double meanGap_ = 1.0;
    int (*syncFn_)(int) = ::fdatasync;
    uint64_t synced_ = 0, syncs_ = 0;

    // (first, last] ticket ranges of syncs that failed, with their error: a record in one may
    // not be on disk even if a later sync succeeded (Linux forgets the failed dirty pages).
    std::vector<std::pair<std::pair<uint64_t, uint64_t>, std::string>> failed_;
};

}  // namespace tessera::coord
