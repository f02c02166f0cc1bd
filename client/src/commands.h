// Subcommands of the `tessera` program, one file each. A file adds its subcommand with
//     TESSERA_COMMAND(addFooCommand);
// where addFooCommand(CLI::App&, std::function<int()>& run) registers the subcommand and
// sets `run` when it is chosen.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <vector>

namespace tessera::cli {

// Exit codes shared by every subcommand.
enum Exit { kOk = 0, kFailed = 1, kUsage = 2, kUnreachable = 3 };

using CommandAdder = void (*)(CLI::App& app, std::function<int()>& run);

inline std::vector<std::pair<int, CommandAdder>>& commandRegistry() {
    static std::vector<std::pair<int, CommandAdder>> r;
    return r;
}

struct CommandRegistrar {
    CommandRegistrar(int order, CommandAdder f) { commandRegistry().push_back({order, f}); }
};

// `order` fixes where the subcommand appears in --help.
#define TESSERA_COMMAND(order, fn) \
    static const ::tessera::cli::CommandRegistrar tessera_cmd_##fn(order, fn)

}  // namespace tessera::cli
