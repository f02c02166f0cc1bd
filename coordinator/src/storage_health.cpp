#include "storage_health.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace tessera::coord {

void StorageHealth::failed(const std::string& what, const std::string& error) {
    std::lock_guard<std::mutex> g(mu_);
    const auto now = Clock::now();
    ++errors_;
    if (!failing_) {
        failing_ = true;
        since_ = now;
        lastLog_ = now;
        suppressed_ = 0;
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

void StorageHealth::succeeded() {
    std::lock_guard<std::mutex> g(mu_);
    if (!failing_) return;
    failing_ = false;
    spdlog::warn("event=storage-recovered seconds={:.1f} last_error=\"{}\"",
                 std::chrono::duration<double>(Clock::now() - since_).count(), error_);
    error_.clear();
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
    succeeded();
    return true;
}

}  // namespace tessera::coord
