#include <spdlog/spdlog.h>

#include <cstdio>
#include <exception>

#include "commands.h"
#include "tessera/error.h"

int main(int argc, char** argv) {
    CLI::App app{"Tessera: a distributed renderer for Nori scenes"};
    app.set_version_flag("--version", std::string("tessera ") + TESSERA_VERSION);
    app.require_subcommand(1);
    std::function<int()> run;
    tessera::cli::addRenderCommand(app, run);
    tessera::cli::addDiffCommand(app, run);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        int code = app.exit(e);
        return code == 0 ? 0 : tessera::cli::kUsage;
    }
    try {
        return run();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return tessera::cli::kFailed;
    }
}
