// What a worker tells the coordinator about its machine at registration (shown by
// `tessera workers`): read from /proc and sysconf, each left empty or 0 where the system
// does not say.
#pragma once

#include <cstdint>
#include <string>

namespace tessera::workersvc {

struct HostFacts {
    std::string hostName;
    std::string cpuModel;  // /proc/cpuinfo's "model name" of the first processor
    int cores = 0;         // online logical processors
    uint64_t memoryBytes = 0;
    std::string embreeIsa;  // the code path Embree traces with
};

// `forcedIsa`: the worker's --embree-isa (empty: Embree's own choice).
HostFacts gatherHostFacts(const std::string& forcedIsa);
// The one-minute load average (/proc/loadavg); negative where it cannot be read.
double loadAverage();
// The memory /proc/meminfo names MemTotal, else the physical pages sysconf counts.
uint64_t totalMemoryBytes();

}  // namespace tessera::workersvc
