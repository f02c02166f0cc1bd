// Request validation on submit: the bytes are a serialized JobSpec (as the SubmitJob RPC
// receives it); it is parsed and handed to Coordinator::submit in-process, against a state
// folder that holds the blobs the seeds name (fuzz_seeds writes the same ones). Any input
// must be accepted or refused with a status; a crash, a sanitizer report or an escaping
// exception is a finding.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "coordinator.h"
#include "fuzz_blobs.h"
#include "store.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/farm/json.h"

using namespace tessera;

namespace {

std::unique_ptr<coord::Coordinator> makeCoordinator(const std::filesystem::path& dir) {
    coord::CoordinatorOptions o;
    o.stateDir = dir;
    // The default limits admit 16384x16384 jobs, whose buffers take gigabytes: legitimate for
    // a farm, but over libFuzzer's memory limit. Smaller caps keep every check in play.
    o.limits.maxResolution = 2048;
    o.fsync = false;
    auto c = std::make_unique<coord::Coordinator>(o, std::make_unique<coord::MemoryStateStore>());
    for (const std::string& b : fuzzing::seedBlobs()) c->blobs().put(digestOf(b), b);
    return c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::filesystem::path dir = [] {
        spdlog::set_level(spdlog::level::off);
        const char* t = std::getenv("TMPDIR");
        return std::filesystem::path(t ? t : "/tmp") /
               ("tessera-fuzz-jobspec-" + std::to_string(::getpid()));
    }();
    static std::unique_ptr<coord::Coordinator> c = makeCoordinator(dir);
    v1::JobSpec spec;
    if (!spec.ParseFromArray(data, int(size))) return 0;
    std::string id;
    grpc::Status st = c->submit(spec, &id);
    if (st.ok()) {
        // What clients then read of it survives the protocol and the strict JSON writer.
        for (const v1::JobInfo& j : c->listJobs()) {
            v1::JobInfo back;
            if (!back.ParseFromString(j.SerializeAsString())) std::abort();
            (void)farm::jobJson(j).dump();
        }
    }
    // An accepted job holds its buffers until the coordinator goes: start afresh so that
    // memory stays flat over millions of inputs.
    if (st.ok()) c = makeCoordinator(dir);
    return 0;
}
