#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>

#include "commands.h"
#include "tessera/build_info.h"
#include "tessera/embree_isas.h"
#include "tessera/error.h"

namespace {

size_t editDistance(const std::string& a, const std::string& b) {
    std::vector<size_t> d(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) d[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t prev = d[0];
        d[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            size_t cur = d[j];
            d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0 : 1)});
            prev = cur;
        }
    }
    return d[b.size()];
}

// CLI11 reports a misspelt subcommand as "A subcommand is required": name it instead, with
// the nearest real one.
bool unknownSubcommand(CLI::App& app, int argc, char** argv) {
    if (argc < 2 || argv[1][0] == '-') return false;
    const std::string given = argv[1];
    std::string best;
    size_t bestD = SIZE_MAX;
    for (const CLI::App* c : app.get_subcommands([](CLI::App*) { return true; })) {
        if (c->get_name() == given) return false;
        size_t d = editDistance(given, c->get_name());
        if (d < bestD) bestD = d, best = c->get_name();
    }
    std::string hint = bestD <= 2 ? " (did you mean '" + best + "'?)" : "";
    std::fprintf(stderr, "tessera: error: unknown command '%s'%s; `tessera --help` lists them\n",
                 given.c_str(), hint.c_str());
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "Tessera: render Nori scenes on this machine (render, test, diff, report) or on a farm "
        "of workers behind a coordinator (submit, jobs, status, watch, fetch, cancel, pause, "
        "resume, extend, priority, retry, delete, units, workers, worker)"};
    app.set_version_flag(
        "--version", [] { return tessera::versionReport("tessera", tessera::embreeIsaSummary()); });
    app.require_subcommand(1);
    app.footer(
        "Exit codes: 0 ok, 1 the job failed or was cancelled (or another failure), 2 bad "
        "arguments or scene, 3 coordinator unreachable, 4 no such job or worker, 130 "
        "interrupted.");
    std::function<int()> run;
    auto cmds = tessera::cli::commandRegistry();
    std::sort(cmds.begin(), cmds.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (auto& [order, add] : cmds) add(app, run);
    if (unknownSubcommand(app, argc, argv)) return tessera::cli::kUsage;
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
    } catch (const tessera::cli::UsageError& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return tessera::cli::kUsage;
    } catch (const tessera::SceneError& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return tessera::cli::kUsage;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tessera: error: %s\n", e.what());
        return tessera::cli::kFailed;
    }
}
