// Pieces every farm program shares: the coordinator's address, digest conversions, state
// names.
#pragma once

#include <string>
#include <string_view>

#include "tessera/digest.h"
#include "tessera/v1/common.pb.h"

namespace tessera::farm {

inline constexpr int kDefaultPort = 7411;
// The largest gRPC message any farm program sends or accepts (tiles, blob chunks, results).
inline constexpr int kMaxMessageBytes = 64 << 20;

// $TESSERA_COORDINATOR, else 127.0.0.1:<kDefaultPort>.
std::string defaultCoordinatorAddress();

v1::Digest toProto(const Digest& d);
Digest fromProto(const v1::Digest& d);
// Lower-case state name without the prefix ("queued", "running", ...).
std::string stateName(v1::JobState s);
bool isTerminal(v1::JobState s);
double nowUnix();

// True when a manifest path stays inside the job's folder wherever it is materialised:
// relative, '/'-separated, and without empty, '.' or '..' parts or backslashes.
bool isSafeRelativePath(std::string_view path);

}  // namespace tessera::farm
