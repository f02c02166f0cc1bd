// What the fleet and soak benchmarks share: a real tessera-coordinator started as a child
// process on a loopback port, its CPU and memory read from /proc, and tile results as a
// worker returns them (no renderer).
#pragma once

#include <fmt/format.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tessera/farm/common.h"
#include "tessera/tiling.h"
#include "tessera/v1/worker.pb.h"
#include "tessera/weighted_tile.h"

extern char** environ;

namespace tessera::bench {

// utime + stime of a process, in seconds (/proc/PID/stat fields 14 and 15).
inline double processCpuSeconds(pid_t pid) {
    std::ifstream in(fmt::format("/proc/{}/stat", pid));
    std::string s((std::istreambuf_iterator<char>(in)), {});
    const size_t close = s.rfind(')');  // the command name may hold spaces
    if (close == std::string::npos) return 0;
    std::istringstream rest(s.substr(close + 2));
    std::string field;
    unsigned long long utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> field; ++i) {
        if (i == 14) utime = std::stoull(field);
        if (i == 15) stime = std::stoull(field);
    }
    return double(utime + stime) / double(sysconf(_SC_CLK_TCK));
}

// A line of /proc/PID/status in MiB ("VmRSS", "VmHWM").
inline double statusMiB(pid_t pid, const std::string& key) {
    std::ifstream in(fmt::format("/proc/{}/status", pid));
    for (std::string line; std::getline(in, line);)
        if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) / 1024.0;
    return 0;
}

inline double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))];
}

// A tile result as a worker returns it: noise-like radiance (so that the EXR compresses like
// a rendered tile), one sample per pixel per sample of the pass (what the coordinator's
// checks accept), encoded as the worker encodes tiles.
inline std::string tileFor(const v1::WorkUnit& u) {
    WeightedTile t;
    Rect r = farm::fromProto(u.tile());
    t.allocate(r, 0, u.width(), u.height());
    t.sampleBegin = u.sample_begin();
    t.sampleEnd = u.sample_end();
    const float n = float(u.sample_end() - u.sample_begin());
    std::minstd_rand rng(u.unit() + 1);
    for (size_t i = 0; i < t.pixelCount(); ++i) {
        for (int c = 0; c < 3; ++c) t.rgbw[i * 4 + c] = n * float(rng() % 65536) / 65536.0f;
        t.rgbw[i * 4 + 3] = n;
        t.count[i] = uint32_t(n);
    }
    return encodeTileExr(t);
}

// Every thread of process `pid` onto `cpu` alone (the threads it starts later inherit that
// from their starter). Walks its threads until a walk moves none, so that one started during a
// walk is not missed.
inline bool pinProcess(pid_t pid, int cpu) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    std::set<pid_t> done;
    for (int walk = 0; walk < 10; ++walk) {
        bool moved = false;
        std::error_code ec;
        for (const auto& e :
             std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
            const pid_t tid = pid_t(std::stol(e.path().filename().string()));
            if (done.count(tid)) continue;
            if (sched_setaffinity(tid, sizeof one, &one) != 0 && errno != ESRCH) return false;
            done.insert(tid);
            moved = true;
        }
        if (ec) return false;
        if (!moved) return true;
    }
    return true;
}

// A coordinator child process listening on 127.0.0.1:0 with `--port-file` in `scratch`.
class CoordinatorProcess {
public:
    // Starts `program` with `args` (after its name) and waits up to a minute for its port;
    // on failure, *error says why and port() is 0.
    CoordinatorProcess(const std::string& program, std::vector<std::string> args,
                       const std::filesystem::path& scratch, std::string* error) {
        const std::filesystem::path portFile = scratch / "port";
        std::filesystem::remove(portFile);
        args.insert(args.begin(),
                    {program, "--listen", "127.0.0.1:0", "--port-file", portFile.string()});
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        if (posix_spawn(&pid_, program.c_str(), nullptr, nullptr, argv.data(), environ) != 0) {
            pid_ = 0;
            *error = "cannot start " + program;
            return;
        }
        for (auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
             std::chrono::steady_clock::now() < until && !port_;) {
            std::ifstream in(portFile);
            if (!(in >> port_)) port_ = 0;
            if (!port_) std::this_thread::sleep_for(std::chrono::milliseconds(50));
            int st = 0;
            if (waitpid(pid_, &st, WNOHANG) == pid_) {
                pid_ = 0;
                *error = "the coordinator exited at its start";
                return;
            }
        }
        if (!port_) *error = "the coordinator did not listen within a minute";
    }
    ~CoordinatorProcess() { stop(); }
    CoordinatorProcess(const CoordinatorProcess&) = delete;
    CoordinatorProcess& operator=(const CoordinatorProcess&) = delete;

    // SIGTERM (it checkpoints and exits) and waits; returns its exit status, -1 if none ran.
    int stop() {
        if (pid_ <= 0) return -1;
        kill(pid_, SIGTERM);
        int st = 0;
        waitpid(pid_, &st, 0);
        pid_ = 0;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    }
    pid_t pid() const { return pid_; }
    int port() const { return port_; }

private:
    pid_t pid_ = 0;
    int port_ = 0;
};

}  // namespace tessera::bench
