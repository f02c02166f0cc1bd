// A farm job's convergence log on the coordinator (docs/convergence.md, "Farm jobs"):
// opened for a job, a row after merges, the job's reference image for the true error, and
// the log as the dashboard and GetConvergenceLog read it.
#pragma once

#include <grpcpp/support/status.h>

#include <mutex>
#include <string>
#include <vector>

#include "farm_state.h"
#include "job.h"

namespace tessera::coord {

class JobLogs {
public:
    explicit JobLogs(FarmState& s) : s_(s) {}

    struct ConvergencePoint {
        double seconds = 0;         // since the job started running
        double spp = 0;             // mean samples per pixel
        double errorEstimate = -1;  // -1: not known (before two passes)
        int estimateReliable = -1;  // 1: it can be trusted, 0: not, -1: not known
        double relMse = -1;         // against the job's reference; -1: none
    };

    // With s.mu held.
    void openLog(Job& j);
    void logRow(Job& j);
    // The same for a job that goes on (resumed, retried): without it, its log has no true error.
    void reloadReference(Job& j);
    // The rows of the job's log that have an error, in time order; an ended job's are read
    // from its file without the lock.
    grpc::Status convergence(std::unique_lock<std::mutex>& lk, const std::string& id,
                             std::vector<ConvergencePoint>* out);
    // The job's log as CSV (results/JOB.convergence.csv), read without the lock.
    grpc::Status convergenceLog(std::unique_lock<std::mutex>& lk, const std::string& id,
                                std::string* csv);

    // The job's reference image, decoded from its blob; throws if it is missing or bad.
    // Needs no lock.
    Image loadReference(const v1::JobSpec& s) const;

private:
    FarmState& s_;
};

}  // namespace tessera::coord
