// Pieces every farm program shares: the coordinator's address, digest conversions, state
// names.
#pragma once

#include <string>
#include <string_view>

#include "tessera/digest.h"
#include "tessera/rect.h"
#include "tessera/v1/common.pb.h"

namespace tessera::farm {

inline constexpr int kDefaultPort = 7411;
// The largest gRPC message any farm program sends or accepts (tiles, blob chunks, results).
inline constexpr int kMaxMessageBytes = 64 << 20;

// $TESSERA_COORDINATOR, else 127.0.0.1:<kDefaultPort>.
std::string defaultCoordinatorAddress();

v1::Digest toProto(const Digest& d);
Digest fromProto(const v1::Digest& d);
void toProto(const Rect& r, v1::TileRect* out);
Rect fromProto(const v1::TileRect& r);
// Lower-case state name without the prefix ("queued", "running", ...).
std::string stateName(v1::JobState s);
bool isTerminal(v1::JobState s);
double nowUnix();

// A manifest path: at most this many bytes, each '/'-separated component at most the second.
inline constexpr size_t kMaxManifestPathBytes = 1024;
inline constexpr size_t kMaxManifestPathComponentBytes = 255;

// Empty when `path` is a canonical relative path that stays inside the job's folder wherever
// it is materialised ("a/b.obj": no empty, "." or ".." component, no leading '/', no
// backslash, no control character or NUL, within the lengths above), else what is wrong, for
// a message.
std::string manifestPathProblem(std::string_view path);

}  // namespace tessera::farm
