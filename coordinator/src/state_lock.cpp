#include "state_lock.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "tessera/error.h"

namespace tessera::coord {

namespace {

std::string readAll(int fd) {
    std::string s;
    char buf[512];
    ssize_t n;
    if (lseek(fd, 0, SEEK_SET) < 0) return s;
    while ((n = read(fd, buf, sizeof buf)) > 0 && s.size() < 4096) s.append(buf, size_t(n));
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
    return s;
}

}  // namespace

StateLock::StateLock(const std::filesystem::path& stateDir) : path_(stateDir / "lock") {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throwError("cannot open {}: {}", path_.string(), std::strerror(errno));
    if (flock(fd_, LOCK_EX | LOCK_NB) != 0) {
        const int err = errno;
        std::string holder = err == EWOULDBLOCK ? readAll(fd_) : std::string();
        ::close(fd_);
        fd_ = -1;
        if (err != EWOULDBLOCK)
            throwError("cannot lock {}: {}", path_.string(), std::strerror(err));
        throwError(
            "the state folder {} is in use by {}: stop that coordinator first, or give "
            "this one another --state",
            stateDir.string(),
            holder.empty() ? std::string("another process") : printable(holder, 200));
    }
    describe("starting");
}

void StateLock::describe(const std::string& what) {
    char host[256] = {0};
    gethostname(host, sizeof host - 1);
    char when[32] = {0};
    std::time_t now = std::time(nullptr);
    std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    const std::string who = fmt::format("tessera-coordinator pid {} on {} ({}, since {})\n",
                                        getpid(), host, what, when);
    // Only a note for whoever finds the folder in use: the lock is the flock, so a disk too
    // full to take the note does not keep the coordinator from starting.
    if (ftruncate(fd_, 0) != 0 || pwrite(fd_, who.data(), who.size(), 0) != ssize_t(who.size()))
        spdlog::warn("event=lock-note-unwritten file={} error=\"{}\"", path_.string(),
                     std::strerror(errno));
}

StateLock::~StateLock() {
    // The lock goes with the descriptor; the file stays (removing it would race a starter).
    if (fd_ >= 0) ::close(fd_);
}

}  // namespace tessera::coord
