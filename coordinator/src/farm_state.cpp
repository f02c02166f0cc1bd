#include "farm_state.h"

namespace tessera::coord {

FarmState::FarmState(CoordinatorOptions o, std::unique_ptr<StateStore> s)
    : opts(std::move(o)),
      store(std::move(s)),
      blobs(opts.stateDir / "blobs"),
      resultsDir(opts.stateDir / "results"),
      tmpDir(opts.stateDir / "tmp"),
      jobsDir(opts.stateDir / "jobs") {
    opts.limits = resolveLimits(opts.limits);
}

}  // namespace tessera::coord
