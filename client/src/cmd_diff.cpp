// `tessera diff A.exr B.exr`: error metrics of A against the reference B. An image in a
// display format (PNG, JPEG: sRGB) is decoded to linear first, and stderr says which.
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
// One line naming the files that were decoded from sRGB, so that a comparison across
// encodings is never silent.
void noteConversion(const std::string& a, const std::string& encA, const std::string& b,
                    const std::string& encB) {
    if (!encA.empty() && !encB.empty())
        fmt::print(stderr, "tessera: {} and {} are {}: converted to linear before comparing\n", a,
                   b, encA == encB ? encA : encA + " and " + encB);
    else if (!encA.empty() || !encB.empty())
        fmt::print(stderr, "tessera: {} is {}: converted to linear before comparing\n",
                   encA.empty() ? b : a, encA.empty() ? encB : encA);
}
}  // namespace

static void addDiffCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<DiffArgs>();
    CLI::App* c = app.add_subcommand(
        "diff",
        "Compare an image against a reference (EXR, or any format OpenImageIO reads; PNG and "
        "JPEG are decoded from sRGB to linear first)");
    c->add_option("image", a->a, "Image to judge")->required()->check(CLI::ExistingFile);
    c->add_option("reference", a->b, "Reference image")->required()->check(CLI::ExistingFile);
    c->add_flag("--json", a->json, "Print JSON");
    c->add_option("--max-relmse", a->maxRelmse, "Exit 1 when relMSE exceeds this");
    c->callback([a, &run] {
        run = [a] {
            std::string encA, encB;
            const Image imgA = readAnyImage(a->a, &encA), imgB = readAnyImage(a->b, &encB);
            noteConversion(a->a, encA, a->b, encB);
            ImageDiff d = compareImages(imgA, imgB);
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
