#include "farm_state.h"

#include <algorithm>

namespace tessera::coord {

FarmState::FarmState(CoordinatorOptions o, std::unique_ptr<StateStore> s)
    : opts(std::move(o)),
      store(std::move(s)),
      blobs(opts.stateDir / "blobs"),
      resultsDir(opts.stateDir / "results"),
      tmpDir(opts.stateDir / "tmp"),
      jobsDir(opts.stateDir / "jobs"),
      leases(std::max(opts.endedLeaseKeep, opts.leaseTtl * 4), opts.maxEndedLeases),
      // Seen within three lease periods (and at least ten seconds): the listing's rule.
      workers(std::max(opts.leaseTtl * 3, std::chrono::milliseconds(10000))) {
    opts.limits = resolveLimits(opts.limits);
}

}  // namespace tessera::coord
