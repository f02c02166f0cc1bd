// `tessera diff A.exr B.exr`: error metrics of A against the reference B.
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "image_any.h"
#include "tessera/image.h"

namespace tessera::cli {

namespace {
struct DiffArgs {
    std::string a, b;
    bool json = false;
    double maxRelmse = -1;
};
}  // namespace

static void addDiffCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<DiffArgs>();
    CLI::App* c = app.add_subcommand(
        "diff", "Compare an image against a reference (EXR, or any format OpenImageIO reads)");
    c->add_option("image", a->a, "Image to judge")->required()->check(CLI::ExistingFile);
    c->add_option("reference", a->b, "Reference image")->required()->check(CLI::ExistingFile);
    c->add_flag("--json", a->json, "Print JSON");
    c->add_option("--max-relmse", a->maxRelmse, "Exit 1 when relMSE exceeds this");
    c->callback([a, &run] {
        run = [a] {
            ImageDiff d = compareImages(readAnyImage(a->a), readAnyImage(a->b));
            bool fail = a->maxRelmse >= 0 && !(d.relmse <= a->maxRelmse);
            if (a->json) {
                nlohmann::json j{{"mse", d.mse},
                                 {"rmse", d.rmse},
                                 {"relmse", d.relmse},
                                 {"max_abs", d.maxAbs},
                                 {"differing_pixels", d.differingPixels},
                                 {"pixels", d.pixels},
                                 {"pass", !fail}};
                fmt::print("{}\n", j.dump());
            } else {
                fmt::print(
                    "MSE {:.6g}  RMSE {:.6g}  relMSE {:.6g}  max |diff| {:.6g}  differing pixels "
                    "{}/{}\n",
                    d.mse, d.rmse, d.relmse, d.maxAbs, d.differingPixels, d.pixels);
            }
            return fail ? int(kFailed) : int(kOk);
        };
    });
}

TESSERA_COMMAND(14, addDiffCommand);

}  // namespace tessera::cli
