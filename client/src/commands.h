// Subcommands of the `tessera` program, one file each. A file adds its subcommand with
//     TESSERA_COMMAND(50, addFooCommand);   // 50: its place in --help
// where addFooCommand(CLI::App&, std::function<int()>& run) registers the subcommand and
// sets `run` when it is chosen.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tessera::cli {

// Exit codes shared by every subcommand (README, "The farm").
enum Exit {
    kOk = 0,
    kFailed = 1,         // the job failed or was cancelled; any other failure
    kUsage = 2,          // bad arguments, a bad scene, a request the coordinator refused
    kUnreachable = 3,    // no coordinator at the address
    kNotFound = 4,       // no such job or worker
    kInterrupted = 130,  // Ctrl-C (128 + SIGINT, as shells report it)
};

// A bad argument or combination of them: exit code kUsage.
class UsageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// `--camera-convention nori|nori2015`, shared by `render` and `submit`.
inline void addCameraConventionOption(CLI::App* c, std::string& value) {
    c->add_option("--camera-convention", value,
                  "Film x direction of the perspective camera: nori (today's Nori and Mitsuba, "
                  "the default) or nori2015 (the 2015 ETH course code, mirrored against it)")
        ->check(CLI::IsMember({"nori", "nori2015"}));
}

using CommandAdder = void (*)(CLI::App& app, std::function<int()>& run);

inline std::vector<std::pair<int, CommandAdder>>& commandRegistry() {
    static std::vector<std::pair<int, CommandAdder>> r;
    return r;
}

struct CommandRegistrar {
    CommandRegistrar(int order, CommandAdder f) { commandRegistry().push_back({order, f}); }
};

// For options that must be > 0: CLI::PositiveNumber's message prints its range, whose upper
// end is the largest double written out in full (309 digits).
inline const CLI::Validator& positive() {
    static const CLI::Validator v(
        [](std::string& s) -> std::string {
            try {
                size_t used = 0;
                double x = std::stod(s, &used);
                if (used == s.size() && x > 0) return {};
            } catch (const std::exception&) {
            }
            return "must be a number greater than 0, not '" + s + "'";
        },
        "POSITIVE");
    return v;
}

// `order` fixes where the subcommand appears in --help.
#define TESSERA_COMMAND(order, fn) \
    static const ::tessera::cli::CommandRegistrar tessera_cmd_##fn(order, fn)

}  // namespace tessera::cli
