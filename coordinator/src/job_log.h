// A farm job's convergence log (docs/convergence.md): the rows a local render writes, with
// source=farm, kept beside the job's results (results/JOB.convergence.csv, appended a line at a
// time so that it survives a restart) and in memory for the dashboard while the job runs. A
// row goes in at every `step` merged units and when a pass completes (a quarter step after
// the last row at least), from the first pass complete on (before, the image is partly
// black), so that a job of only a few passes still has points to plot; a job has at most
// about a thousand rows.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "tessera/convergence.h"

namespace tessera::coord {

class JobLog {
public:
    // Rows every `step` merged units: a quarter of the image's tiles, and no more than 256
    // rows over all the job's units.
    static uint32_t stepFor(uint32_t tiles, uint64_t units);

    // Starts the log at `path`, keeping the rows already there (a resumed job, which has
    // `done` units merged; a torn last line is dropped).
    void open(const std::filesystem::path& path, const ConvergenceMeta& meta, uint32_t step,
              uint32_t done = 0);
    bool isOpen() const { return writer_.isOpen(); }
    // Whether a row is due after a merge that brought the job to `done` units.
    bool due(uint32_t done, bool passCompleted, bool last) const;
    void append(ConvergenceRecord r, uint32_t done);
    const std::vector<ConvergenceRecord>& rows() const { return rows_; }
    const std::filesystem::path& path() const { return path_; }
    // CPU seconds of the workers as of the last row (to carry on after a restart).
    double lastCpuSeconds() const { return rows_.empty() ? 0 : rows_.back().cpuSeconds; }
    void close();  // the file stays; the rows are read back from it

private:
    ConvergenceLogWriter writer_;
    std::filesystem::path path_;
    std::vector<ConvergenceRecord> rows_;
    uint32_t step_ = 1, lastDone_ = 0;
};

}  // namespace tessera::coord
