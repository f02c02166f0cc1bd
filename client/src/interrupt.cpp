#include "interrupt.h"

#include <signal.h>
#include <unistd.h>

#include <cstring>

#include "commands.h"

namespace tessera::cli {

namespace {

// The handler may only write(2) and _exit(2): the message is composed beforehand.
char gMessage[1024];
size_t gLength = 0;
std::atomic<bool> gFlag{false};
volatile sig_atomic_t gExitAtOnce = 1;

void handler(int) {
    if (gFlag.load() || gExitAtOnce) {
        if (gExitAtOnce && !gFlag.load()) {
            ssize_t n = write(STDERR_FILENO, gMessage, gLength);
            (void)n;
        }
        _exit(kInterrupted);
    }
    gFlag.store(true);
    ssize_t n = write(STDERR_FILENO, gMessage, gLength);
    (void)n;
}

void install(const std::string& message, bool exitAtOnce) {
    // On a terminal the line may hold a progress bar: clear it first.
    std::string m = std::string(isatty(STDERR_FILENO) ? "\r\033[K" : "") +
                    "tessera: interrupted: " + message + "\n";
    if (m.size() >= sizeof gMessage) m.resize(sizeof gMessage - 2), m += "\n";
    std::memcpy(gMessage, m.data(), m.size());
    gLength = m.size();
    gExitAtOnce = exitAtOnce ? 1 : 0;
    struct sigaction sa {};
    sa.sa_handler = handler;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
}

}  // namespace

void onInterrupt(const std::string& message) { install(message, true); }

const std::atomic<bool>& interruptFlag(const std::string& message) {
    install(message, false);
    return gFlag;
}

}  // namespace tessera::cli
