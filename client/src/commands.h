// Subcommands of the `tessera` program, one file each.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace tessera::cli {

// Exit codes shared by every subcommand.
enum Exit { kOk = 0, kFailed = 1, kUsage = 2, kUnreachable = 3 };

// Each registers its subcommand and sets `run` to what executes it.
void addRenderCommand(CLI::App& app, std::function<int()>& run);
void addDiffCommand(CLI::App& app, std::function<int()>& run);

}  // namespace tessera::cli
