// Pieces every farm program shares: the coordinator's address, digest conversions, state
// names.
#pragma once

#include <string>

#include "tessera/digest.h"
#include "tessera/v1/common.pb.h"

namespace tessera::farm {

inline constexpr int kDefaultPort = 7411;

// $TESSERA_COORDINATOR, else 127.0.0.1:<kDefaultPort>.
std::string defaultCoordinatorAddress();

v1::Digest toProto(const Digest& d);
Digest fromProto(const v1::Digest& d);
// Lower-case state name without the prefix ("queued", "running", ...).
std::string stateName(v1::JobState s);
bool isTerminal(v1::JobState s);
double nowUnix();

}  // namespace tessera::farm
