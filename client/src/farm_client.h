// What the farm subcommands share: the connection, error → exit-code mapping, JSON views,
// the progress watcher and result download.
#pragma once

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "commands.h"
#include "tessera/farm/common.h"
#include "tessera/farm/json.h"
#include "tessera/farm/security_cli.h"
#include "tessera/v1/client.grpc.pb.h"

namespace tessera::cli {

// An error that ends a farm command with a given exit code.
class FarmError : public std::runtime_error {
public:
    FarmError(int code, const std::string& msg) : std::runtime_error(msg), code_(code) {}
    int code() const { return code_; }

private:
    int code_;
};

class FarmClient {
public:
    explicit FarmClient(const std::string& address);
    v1::ClientService::Stub& stub() { return *stub_; }
    const std::string& address() const { return address_; }
    // Throws FarmError: kUnreachable when the coordinator cannot be reached (no connection,
    // or no answer in time), kFailed (or kUsage for a bad request) when it answered, with
    // what it said: worded as a user reads it (the action, never the name of the call `rpc`).
    void check(const grpc::Status& s, const std::string& rpc) const;
    // A context with a deadline (seconds; 0: none).
    static std::unique_ptr<grpc::ClientContext> context(double seconds = 30);

    v1::JobInfo getJob(const std::string& id);
    // Every job, page by page (ListJobs answers at most 1000 at a time).
    v1::ListJobsReply listJobs();
    // Follows a job's events until it ends (reconnecting and resuming from the last sequence
    // if the stream breaks); calls `onEvent` for each, returns the final job info.
    v1::JobInfo watch(
        const std::string& id,
        const std::function<void(const v1::WatchJobReply&, const v1::JobInfo&)>& onEvent);
    // The job's convergence log (docs/convergence.md) into `csvPath`, its `# image=` naming
    // `imageName` (the job's image as it lies beside the log here).
    void fetchLog(const std::string& id, const std::string& csvPath, const std::string& imageName);
    // Downloads the result into `path`; returns spp reached. `format` EXR or PNG.
    uint64_t fetch(const std::string& id, bool partial, v1::ResultFormat format,
                   const std::string& path, bool* final = nullptr);

private:
    std::string address_;
    std::shared_ptr<grpc::Channel> channel_;
    std::unique_ptr<v1::ClientService::Stub> stub_;
};

// OUT.convergence.csv beside OUT.exr, as `tessera render` names its log.
std::string logPathBeside(const std::string& exr);

// Adds --coordinator to a subcommand, defaulting to $TESSERA_COORDINATOR or the local port.
// --coordinator plus the token and TLS options (see tessera/farm/security_cli.h).
void addCoordinatorOption(CLI::App* c, std::string& address);
farm::SecurityFlags& securityFlags();
// Runs a farm command, turning FarmError into its exit code and message.
int runFarmCommand(const std::function<int()>& f);

// "42% 3/8 passes 120/320 units 24 spp" (the percentage from farm::jobProgress).
std::string progressText(const v1::JobInfo& j);
// What follows an error estimate, in parentheses: "reliable", or "not reliable: " and why.
std::string reliabilityText(v1::EstimateReliability r);
// "4.2s", "3m07s", "2h05m", "1d03h"; "-" for a negative value.
std::string formatSeconds(double s);
// Watches with a progress bar (a line per pass when stderr is not a terminal), rate and
// ETA from the job's start; returns the final job info.
v1::JobInfo watchWithProgress(FarmClient& fc, const std::string& id);
// Exit code for a job that ended in `j`'s state, after printing why when it did not succeed.
int exitForJob(const v1::JobInfo& j);

}  // namespace tessera::cli
