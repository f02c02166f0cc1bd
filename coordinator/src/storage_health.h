// Whether the coordinator can write its state folder. A failed journal append or sync,
// checkpoint, database save or result write marks it failing; while it fails no units are
// handed out (workers wait in their long poll instead of rendering results that cannot be
// recorded) and merges are refused with UNAVAILABLE. It recovers at the first write that
// succeeds again, including the probe the coordinator writes every half second meanwhile.
// Thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>

namespace tessera::coord {

class StorageHealth {
public:
    using Clock = std::chrono::steady_clock;
    // `what` failed with `error`: logged at the first failure and then at most every 10 s.
    void failed(const std::string& what, const std::string& error);
    // A write went through: logs the recovery if it was failing.
    void succeeded();
    bool failing() const;
    // "cannot sync ...: Input/output error (for 8.2 s)", empty when healthy.
    std::string message() const;
    uint64_t errors() const;  // failures since start
    // Writes, syncs and removes a small file in `dir`; true (and succeeded()) when it worked.
    // `sync` replaces fdatasync in tests.
    bool probe(const std::filesystem::path& dir, int (*sync)(int) = nullptr);

private:
    mutable std::mutex mu_;
    bool failing_ = false;
    std::string error_;
    Clock::time_point since_{}, lastLog_{};
    uint64_t errors_ = 0, suppressed_ = 0;
};

}  // namespace tessera::coord
