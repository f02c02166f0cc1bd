#include "storage_health.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace tessera::coord {

void StorageHealth::failed(const std::string& what, const std::string& error,
                           Clock::time_point now) {
    std::lock_guard<std::mutex> g(mu_);
    ++errors_;
    lastFailure_ = now;
    if (!failing_) {
        failing_ = true;
        ++episodes_;
        since_ = now;
        lastLog_ = now;
        suppressed_ = 0;
        // Failing again soon after a recovery (a disk that is nearly full takes the small
        // probe but not the next journal record): the next recovery waits twice as long.
        if (episodes_ > 1 && now - recoveredAt_ < kRelapse) hold_ = std::min(hold_ * 2, kMaxHold);
        spdlog::error(
            "event=storage-failing what={} error=\"{}\": no units are handed out "
            "until the state folder can be written again",
            what, error);
    } else if (now - lastLog_ >= std::chrono::seconds(10)) {
        spdlog::error(
            "event=storage-failing what={} error=\"{}\" seconds={:.1f} "
            "failures_since_last_line={}",
            what, error, std::chrono::duration<double>(now - since_).count(), suppressed_);
        lastLog_ = now;
        suppressed_ = 0;
    } else {
        ++suppressed_;
    }
    error_ = fmt::format("{}: {}", what, error);
}

bool StorageHealth::succeeded(Clock::time_point now) {
    std::lock_guard<std::mutex> g(mu_);
    if (!failing_) {
        if (now - recoveredAt_ >= kRelapse) hold_ = kMinHold;
        return true;
    }
    // Recovered only once writes have worked for the hold since the last failure.
    if (now - lastFailure_ < hold_) return false;
    failing_ = false;
    recoveredAt_ = now;
    spdlog::warn("event=storage-recovered seconds={:.1f} last_error=\"{}\"",
                 std::chrono::duration<double>(now - since_).count(), error_);
    error_.clear();
    return true;
}

bool StorageHealth::failing() const {
    std::lock_guard<std::mutex> g(mu_);
    return failing_;
}

std::string StorageHealth::message() const {
    std::lock_guard<std::mutex> g(mu_);
    if (!failing_) return {};
    return fmt::format("{} (for {:.1f} s)", error_,
                       std::chrono::duration<double>(Clock::now() - since_).count());
}

uint64_t StorageHealth::errors() const {
    std::lock_guard<std::mutex> g(mu_);
    return errors_;
}

bool StorageHealth::probe(const std::filesystem::path& dir, int (*sync)(int)) {
    if (!sync) sync = ::fdatasync;
    const std::filesystem::path p = dir / ".write-probe";
    int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    std::string error;
    if (fd < 0) {
        error = std::strerror(errno);
    } else {
        const char byte = 'p';
        if (::write(fd, &byte, 1) != 1 || sync(fd) != 0) error = std::strerror(errno);
        ::close(fd);
        ::unlink(p.c_str());
    }
    if (!error.empty()) {
        failed("write probe " + p.string(), error);
        return false;
    }
    return succeeded();
}

}  // namespace tessera::coord
