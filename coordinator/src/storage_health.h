// Whether the coordinator can write its state folder. A failed journal append or sync,
// checkpoint, database save or result write marks it failing; while it fails no units are
// handed out (workers wait in their long poll instead of rendering results that cannot be
// recorded) and merges are refused with UNAVAILABLE. It recovers once writes have succeeded
// for a hold time after the last failure (including the probe the coordinator writes every
// half second meanwhile): one second, doubled up to 30 s each time it fails again within 30 s
// of recovering, so that a disk that is nearly full does not flap. Thread-safe.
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
    void failed(const std::string& what, const std::string& error,
                Clock::time_point now = Clock::now());
    // A write went through: recovers (and logs it) if the hold since the last failure has
    // passed. Returns whether the state folder counts as working now.
    bool succeeded(Clock::time_point now = Clock::now());
    bool failing() const;
    // "cannot sync ...: Input/output error (for 8.2 s)", empty when healthy.
    std::string message() const;
    uint64_t errors() const;  // failures since start
    // Writes, syncs and removes a small file in `dir`; what succeeded() says when it worked,
    // false when it did not.
    // `sync` replaces fdatasync in tests.
    bool probe(const std::filesystem::path& dir, int (*sync)(int) = nullptr);

    static constexpr Clock::duration kMinHold = std::chrono::seconds(1);
    static constexpr Clock::duration kMaxHold = std::chrono::seconds(30);
    static constexpr Clock::duration kRelapse = std::chrono::seconds(30);

private:
    mutable std::mutex mu_;
    bool failing_ = false;
    std::string error_;
    Clock::time_point since_{}, lastLog_{}, lastFailure_{}, recoveredAt_{};
    Clock::duration hold_ = kMinHold;
    uint64_t errors_ = 0, suppressed_ = 0, episodes_ = 0;
};

}  // namespace tessera::coord
