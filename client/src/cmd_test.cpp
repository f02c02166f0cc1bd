// `tessera test FILE.xml`: runs a Nori <test> file (ttest / chi2test); exit 0 when every case
// passes, 1 when one fails or the file cannot be loaded.
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <memory>

#include "commands.h"
#include "tessera/render/nori_tests/test.h"
#include "tessera/render/scene/parser.h"

namespace tessera::cli {

namespace {
struct TestArgs {
    std::string file, sampler;
    uint64_t seed = 0;
    int threads = 0;
};
}  // namespace

static void addTestCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<TestArgs>();
    CLI::App* c = app.add_subcommand("test", "Run a Nori <test> file (ttest, chi2test)");
    c->add_option("file", a->file, "Test XML file (Nori format, <test> root)")
        ->required()
        ->check(CLI::ExistingFile);
    c->add_option("--seed", a->seed, "Random seed (default 0)");
    c->add_option("--threads", a->threads, "Threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    c->add_option(
        "--sampler", a->sampler,
        "Replace every test scene's sampler (independent, sobol, zsobol), keeping its sampleCount");
    c->callback([a, &run] {
        run = [a] {
            std::unique_ptr<tbb::global_control> limit;
            if (a->threads > 0)
                limit = std::make_unique<tbb::global_control>(
                    tbb::global_control::max_allowed_parallelism, size_t(a->threads));
            ParseOptions po;
            po.samplerOverride = a->sampler;
            auto obj = loadSceneFile(a->file, po);
            if (obj->objectType() != ObjectType::Test)
                throw Error(a->file + ": the root element is not <test> (use `tessera render`)");
            const Test& test = static_cast<const Test&>(*obj);
            fmt::print("{}: {}\n", a->file, test.pluginName());
            TestRunOptions opts;
            opts.seed = a->seed;
            bool ok = test.run(opts, stdout);
            fmt::print("{}: {}\n", a->file, ok ? "PASSED" : "FAILED");
            return ok ? int(kOk) : int(kFailed);
        };
    });
}

TESSERA_COMMAND(12, addTestCommand);

}  // namespace tessera::cli
