#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <exception>

#include "commands.h"
#include "tessera/error.h"

int main(int argc, char** argv) {
    CLI::App app{"Tessera: a distributed renderer for Nori scenes"};
    app.set_version_flag("--version", std::string("tessera ") + TESSERA_VERSION);
    app.require_subcommand(1);
    std::function<int()> run;
    auto cmds = tessera::cli::commandRegistry();
    std::sort(cmds.begin(), cmds.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (auto& [order, add] : cmds) add(app, run);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // --help and --version are "errors" with exit code 0: let CLI11 print them.
        if (e.get_exit_code() == 0) return app.exit(e);
        // Anything else is one line, like every other error.
        std::fprintf(stderr, "tessera: error: %s (see --help)\n", e.what());
        return tessera::cli::kUsage;
    }
    try {
        return run();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return tessera::cli::kFailed;
    }
}
