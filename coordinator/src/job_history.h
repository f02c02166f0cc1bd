// What a job's units showed, kept in its record (StateStore::saveJobHistory) so that a
// restart shows it again: each unit merged or not, its failed attempts, who rendered it and
// in how long; of a target-error job each tile's plan and error. An ended job is listed from
// it alone (its buffers are gone); a running one resumes its merges from its checkpoint and
// journals and takes only who rendered what from here.
//
// Layout: magic "TSJH", version, CRC-32 of what follows these 12 bytes, then varints: the
// unit count and per unit (merged, attempts, renderer + 1, seconds as float bits); the tile
// count of the plan (0 for a uniform job) and per tile (passes scheduled, error as double
// bits, trusted); the renderers' names. A unit's failed attempts are kept apart, per unit
// (encodeUnitFailures), as they happen.
#pragma once

#include <string>
#include <vector>

#include "job.h"

namespace tessera::coord {

std::string encodeJobHistory(const Job& j);

// Empty when `bytes` is an intact history of a job of j's layout, applied to *j; else why
// not (and *j is unchanged). `ended`: the units' states and the tile plan are taken too.
std::string applyJobHistory(const std::string& bytes, bool ended, Job* j);

// A unit's latest failed attempts, as the store keeps them.
std::string encodeUnitFailures(const std::vector<v1::UnitAttempt>& attempts);
bool decodeUnitFailures(const std::string& bytes, std::vector<v1::UnitAttempt>* out);

}  // namespace tessera::coord
