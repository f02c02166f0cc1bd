// `tessera fetch JOB -o OUT.exr [--partial]`: download a job's image (and a PNG beside it).
#include <filesystem>

#include "farm_client.h"

namespace tessera::cli {

namespace {
struct FetchArgs {
    std::string job, address, output;
    bool partial = false, noPng = false, json = false, log = false;
};

int fetchCmd(const FetchArgs& a) {
    FarmClient fc(a.address);
    std::string out = a.output.empty() ? a.job + ".exr" : a.output;
    bool final = false;
    uint64_t spp = fc.fetch(a.job, a.partial, v1::RESULT_FORMAT_EXR, out, &final);
    std::string png = std::filesystem::path(out).replace_extension(".png").string();
    if (!a.noPng) fc.fetch(a.job, a.partial, v1::RESULT_FORMAT_PNG, png);
    if (a.json)
        std::printf("%s\n",
                    nlohmann::json{{"id", a.job},
                                   {"output", out},
                                   {"png", a.noPng ? nlohmann::json() : nlohmann::json(png)},
                                   {"final", final},
                                   {"spp_reached", spp}}
                        .dump(2)
                        .c_str());
    std::fprintf(stderr, "%s: %s image, %llu spp complete -> %s\n", a.job.c_str(),
                 final ? "final" : "partial", (unsigned long long)spp, out.c_str());
    if (a.log) {
        const std::string log = logPathBeside(out);
        fc.fetchLog(a.job, log, std::filesystem::path(out).filename().string());
        std::fprintf(stderr, "%s: convergence log -> %s\n", a.job.c_str(), log.c_str());
    }
    return kOk;
}
}  // namespace

static void addFetchCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<FetchArgs>();
    CLI::App* c = app.add_subcommand("fetch", "Download a job's image as EXR (+ PNG)");
    c->add_option("job", a->job, "Job id")->required();
    addCoordinatorOption(c, a->address);
    c->add_option("-o,--output", a->output, "Output EXR (default: <job>.exr)");
    c->add_flag("--partial", a->partial, "The current merge of a job that is not done");
    c->add_flag("--no-png", a->noPng, "Do not write the PNG preview");
    c->add_flag("--json", a->json, "Print what was written as JSON");
    c->add_flag("--log", a->log,
                "Also write the job's convergence log, OUT.convergence.csv beside the image");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return fetchCmd(*a); }); }; });
}

TESSERA_COMMAND(24, addFetchCommand);

}  // namespace tessera::cli
