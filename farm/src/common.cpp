#include "tessera/farm/common.h"

#include <fmt/format.h>

#include <chrono>
#include <cstdlib>

namespace tessera::farm {

std::string defaultCoordinatorAddress() {
    if (const char* e = std::getenv("TESSERA_COORDINATOR"); e && *e) return e;
    return "127.0.0.1:" + std::to_string(kDefaultPort);
}

v1::Digest toProto(const Digest& d) {
    v1::Digest p;
    p.set_sha256(d.sha256);
    p.set_size_bytes(d.size);
    return p;
}

Digest fromProto(const v1::Digest& d) { return {d.sha256(), d.size_bytes()}; }

void toProto(const Rect& r, v1::TileRect* out) {
    out->set_x0(r.x0);
    out->set_y0(r.y0);
    out->set_x1(r.x1);
    out->set_y1(r.y1);
}

Rect fromProto(const v1::TileRect& r) { return {r.x0(), r.y0(), r.x1(), r.y1()}; }

std::string stateName(v1::JobState s) {
    switch (s) {
        case v1::JOB_STATE_QUEUED: return "queued";
        case v1::JOB_STATE_RUNNING: return "running";
        case v1::JOB_STATE_DONE: return "done";
        case v1::JOB_STATE_FAILED: return "failed";
        case v1::JOB_STATE_CANCELLED: return "cancelled";
        case v1::JOB_STATE_PAUSED: return "paused";
        default: return "unknown";
    }
}

bool isTerminal(v1::JobState s) {
    return s == v1::JOB_STATE_DONE || s == v1::JOB_STATE_FAILED || s == v1::JOB_STATE_CANCELLED;
}

double nowUnix() {
    using namespace std::chrono;
    return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string manifestPathProblem(std::string_view p) {
    if (p.size() > kMaxManifestPathBytes)
        return fmt::format("a scene file path has {} bytes; at most {} are accepted", p.size(),
                           kMaxManifestPathBytes);
    for (unsigned char c : p)
        if (c < 0x20 || c == 0x7f) return "a scene file path holds a control character";
    if (p.empty()) return "a scene file path is empty";
    // Printed only now that it is known to be short and printable.
    auto shown = [&] { return fmt::format("scene file path '{}'", p); };
    if (p.front() == '/' || p.find('\\') != std::string_view::npos)
        return shown() + " is not a plain relative path inside the scene's folder";
    // Split on '/' by hand: std::filesystem folds "a//b" into "a/b", which would let two
    // spellings of one file pass a duplicate check.
    for (size_t begin = 0;;) {
        size_t end = p.find('/', begin);
        std::string_view part = p.substr(begin, end == std::string_view::npos ? end : end - begin);
        if (part.empty() || part == "." || part == "..")
            return shown() +
                   " is not a plain relative path inside the scene's folder (no empty, '.' or "
                   "'..' component)";
        if (part.size() > kMaxManifestPathComponentBytes)
            return shown() + fmt::format(" has a component of {} bytes (at most {})", part.size(),
                                         kMaxManifestPathComponentBytes);
        if (end == std::string_view::npos) return {};
        begin = end + 1;
    }
}

}  // namespace tessera::farm
