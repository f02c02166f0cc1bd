// A one-line progress bar, drawn only when stderr is a terminal.
#pragma once

#include <chrono>
#include <optional>
#include <string>

namespace tessera::cli {

class ProgressBar {
public:
    explicit ProgressBar(std::string label);
    // Without `elapsed`, the time since construction and an ETA extrapolated from it;
    // with it (a farm job's own time), `eta` as given ("-" when unknown).
    void update(double fraction, const std::string& extra = "", std::optional<double> elapsed = {},
                std::optional<double> eta = {});
    void finish();

private:
    std::string label_;
    bool tty_;
    bool drawn_ = false;
    std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace tessera::cli
