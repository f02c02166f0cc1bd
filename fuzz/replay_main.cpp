// Runs a libFuzzer target's LLVMFuzzerTestOneInput over given files and folders, without
// libFuzzer: what the ctest `fuzz.replay` (label fuzz) does in the ordinary build, so that
// every seed and every fixed finding of fuzz/regressions/ is replayed on each test run
// without the instrumented clang build that fuzz/run.sh makes for real fuzzing.
//
//   fuzz_TARGET_replay PATH...      (files, or folders read recursively, in name order)
//
// libFuzzer's limits apply as findings, as in fuzz/run.sh: more than 10 s for one input, or a
// single allocation above 2048 MB (its -malloc_limit_mb, which defaults to -rss_limit_mb).
// An exception other than tessera::Error leaves the harness and ends the program. Exit 0
// when every input ran; 1 on a finding or when the paths hold no input at all.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <optional>
#include <string>
#include <vector>

#include "tessera/file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {
constexpr size_t kMallocLimit = size_t(2048) << 20;
constexpr unsigned kTimeoutSeconds = 10;
const char* current = "";  // the input being run, for the messages of a finding

void fatal(const char* what) {
    // Async-signal-safe: write(2) only.
    const char* parts[] = {"replay: FINDING: ", what, " on input ", current, "\n"};
    for (const char* p : parts) (void)!write(2, p, std::char_traits<char>::length(p));
    _exit(1);
}

void onAlarm(int) { fatal("more than 10 s (libFuzzer's -timeout)"); }

void* allocate(size_t n) {
    if (n > kMallocLimit) fatal("a single allocation above 2048 MB (libFuzzer's -malloc_limit_mb)");
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
}  // namespace

// Replaced globally, as libFuzzer's malloc hooks see every allocation of the program.
void* operator new(size_t n) { return allocate(n); }
void* operator new[](size_t n) { return allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

int main(int argc, char** argv) {
    namespace fs = std::filesystem;
    std::vector<std::string> inputs;
    for (int i = 1; i < argc; ++i) {
        fs::path p = argv[i];
        if (fs::is_directory(p)) {
            for (const auto& e : fs::recursive_directory_iterator(p))
                if (e.is_regular_file()) inputs.push_back(e.path().string());
        } else if (fs::is_regular_file(p)) {
            inputs.push_back(p.string());
        } else {
            std::fprintf(stderr, "replay: %s is neither a file nor a folder\n", argv[i]);
            return 1;
        }
    }
    std::sort(inputs.begin(), inputs.end());
    if (inputs.empty()) {
        std::fprintf(stderr, "replay: no input in the given paths\n");
        return 1;
    }
    signal(SIGALRM, onAlarm);
    for (const std::string& path : inputs) {
        std::optional<std::string> bytes = tessera::readWholeFile(path);
        if (!bytes) {
            std::fprintf(stderr, "replay: cannot open %s\n", path.c_str());
            return 1;
        }
        current = path.c_str();
        alarm(kTimeoutSeconds);
        LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size());
        alarm(0);
    }
    std::printf("replay: %zu inputs, no finding\n", inputs.size());
    return 0;
}
