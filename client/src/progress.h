// A one-line progress bar, drawn only when stderr is a terminal.
#pragma once

#include <chrono>
#include <string>

namespace tessera::cli {

class ProgressBar {
public:
    explicit ProgressBar(std::string label);
    void update(double fraction, const std::string& extra = "");
    void finish();

private:
    std::string label_;
    bool tty_;
    bool drawn_ = false;
    std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace tessera::cli
