#include "host_facts.h"

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "tessera/embree_isas.h"

namespace tessera::workersvc {

namespace {

std::string trim(const std::string& s) {
    const size_t b = s.find_first_not_of(" \t");
    const size_t e = s.find_last_not_of(" \t\r\n");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// The value of the first "key : value" line of a /proc file whose key is `key`.
std::string procField(const char* path, const std::string& key) {
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
        const size_t colon = line.find(':');
        if (colon != std::string::npos && trim(line.substr(0, colon)) == key)
            return trim(line.substr(colon + 1));
    }
    return {};
}

}  // namespace

uint64_t totalMemoryBytes() {
    // "MemTotal:       16318412 kB"
    std::istringstream v(procField("/proc/meminfo", "MemTotal"));
    uint64_t kb = 0;
    if (v >> kb && kb > 0) return kb * 1024;
    const long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGE_SIZE);
    return pages > 0 && size > 0 ? uint64_t(pages) * uint64_t(size) : 0;
}

double loadAverage() {
    std::ifstream in("/proc/loadavg");
    double one = -1;
    if (!(in >> one)) return -1;
    return one;
}

HostFacts gatherHostFacts(const std::string& forcedIsa) {
    HostFacts f;
    char host[256] = {0};
    if (gethostname(host, sizeof(host) - 1) == 0) f.hostName = host;
    f.cpuModel = procField("/proc/cpuinfo", "model name");
    // Other architectures name it otherwise (e.g. "Hardware", "cpu model").
    if (f.cpuModel.empty()) f.cpuModel = procField("/proc/cpuinfo", "Hardware");
    const long n = sysconf(_SC_NPROCESSORS_ONLN);
    f.cores = n > 0 ? int(n) : 0;
    f.memoryBytes = totalMemoryBytes();
    // Probing Embree's paths creates a device each: once per process is enough.
    static const std::string isa = embreeIsaInUse(forcedIsa);
    f.embreeIsa = isa;
    return f;
}

}  // namespace tessera::workersvc
