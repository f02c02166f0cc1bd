#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace tessera::cli {

ProgressBar::ProgressBar(std::string label)
    : label_(std::move(label)),
      tty_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_(start_) {}

void ProgressBar::update(double fraction, const std::string& extra,
                         std::optional<double> elapsedGiven, std::optional<double> etaGiven) {
    if (!tty_) return;
    auto now = std::chrono::steady_clock::now();
    if (drawn_ && fraction < 1.0 && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    drawn_ = true;
    double elapsed = std::chrono::duration<double>(now - start_).count();
    std::optional<double> eta;
    if (elapsedGiven) {
        elapsed = *elapsedGiven;
        eta = etaGiven;
    } else if (fraction > 0) {
        eta = elapsed * (1 - fraction) / fraction;
    }
    char etaText[32] = "    -";
    if (eta) std::snprintf(etaText, sizeof etaText, "%5.1fs", *eta);
    const int width = 30;
    int filled = int(fraction * width + 0.5);
    std::string bar(size_t(filled), '#');
    bar.resize(width, '-');
    std::fprintf(stderr, "\r%s [%s] %5.1f%% %6.1fs elapsed, ETA %s %s\033[K", label_.c_str(),
                 bar.c_str(), fraction * 100, elapsed, etaText, extra.c_str());
    std::fflush(stderr);
}

void ProgressBar::finish() {
    if (tty_ && drawn_) std::fprintf(stderr, "\r\033[K");
}

}  // namespace tessera::cli
