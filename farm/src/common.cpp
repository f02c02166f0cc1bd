#include "tessera/farm/common.h"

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

std::string stateName(v1::JobState s) {
    switch (s) {
        case v1::JOB_STATE_QUEUED: return "queued";
        case v1::JOB_STATE_RUNNING: return "running";
        case v1::JOB_STATE_DONE: return "done";
        case v1::JOB_STATE_FAILED: return "failed";
        case v1::JOB_STATE_CANCELLED: return "cancelled";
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

bool isSafeRelativePath(std::string_view path) {
    if (path.empty() || path.front() == '/' || path.find('\\') != std::string_view::npos)
        return false;
    for (size_t begin = 0;;) {
        size_t end = path.find('/', begin);
        std::string_view part = path.substr(begin, end - begin);
        if (part.empty() || part == "." || part == "..") return false;
        if (end == std::string_view::npos) return true;
        begin = end + 1;
    }
}

}  // namespace tessera::farm
