// `tessera render`: render a scene on this machine, without a farm.
#include <fmt/format.h>

#include <filesystem>

#include "commands.h"
#include "progress.h"
#include "render/render.h"
#include "scene/parser.h"
#include "scene/scene.h"
#include "tessera/image.h"

namespace tessera::cli {

namespace {
struct RenderArgs {
    std::string scene, output, integrator;
    uint64_t spp = 0, passSpp = 0, seed = 0;
    int threads = 0, tile = 32;
};
}  // namespace

static void addRenderCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<RenderArgs>();
    CLI::App* c = app.add_subcommand("render", "Render a scene locally to EXR (+ PNG preview)");
    c->add_option("scene", a->scene, "Scene XML file (Nori format)")->required()->check(CLI::ExistingFile);
    c->add_option("-o,--output", a->output, "Output EXR (default: the scene's name, .exr)");
    c->add_option("--spp", a->spp, "Samples per pixel (default: the scene's sampleCount)");
    c->add_option("--pass-spp", a->passSpp, "Samples per pass (default: about 8 passes)");
    c->add_option("--threads", a->threads, "Render threads (default: all cores)")->check(CLI::NonNegativeNumber);
    c->add_option("--seed", a->seed, "Random seed");
    c->add_option("--tile", a->tile, "Tile size in pixels")->check(CLI::PositiveNumber);
    c->add_option("--integrator", a->integrator, "Replace the scene's integrator (Nori name)");
    c->callback([a, &run] {
        run = [a] {
            std::string out = a->output;
            if (out.empty())
                out = std::filesystem::path(a->scene).filename().replace_extension(".exr").string();
            ParseOptions po;
            po.integratorOverride = a->integrator;
            po.sampleCountOverride = uint32_t(a->spp);
            auto t0 = std::chrono::steady_clock::now();
            auto scene = loadScene(a->scene, po);
            double loadSec =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

            LocalRenderOptions ro;
            ro.spp = a->spp;
            ro.passSpp = a->passSpp;
            ro.seed = a->seed;
            ro.threads = a->threads;
            ro.tileSize = a->tile;
            ProgressBar bar("rendering");
            ro.onProgress = [&](size_t done, size_t total) {
                bar.update(double(done) / double(total));
            };
            LocalRenderResult r = renderLocal(*scene, ro);
            bar.finish();

            Image img = r.accumulator.resolve();
            Metadata meta{{"tessera.integrator", scene->integrator()->pluginName()},
                          {"tessera.spp", std::to_string(r.spp)},
                          {"tessera.seed", std::to_string(a->seed)},
                          {"tessera.renderSeconds", fmt::format("{:.3f}", r.seconds)},
                          {"tessera.invalidSamples", std::to_string(r.accumulator.invalidSamples())},
                          {"tessera.version", TESSERA_VERSION},
                          {"tessera.scene", std::filesystem::path(a->scene).filename().string()}};
            if (auto dir = std::filesystem::path(out).parent_path(); !dir.empty())
                std::filesystem::create_directories(dir);
            writeExr(out, img, meta);
            std::string png = std::filesystem::path(out).replace_extension(".png").string();
            writePng(png, img);
            double sps = r.seconds > 0 ? double(r.accumulator.totalSamples()) / r.seconds : 0;
            fmt::print("{}: {}x{} {} spp {} in {:.2f}s (load {:.2f}s), {:.3g} samples/s, {} invalid samples -> {}\n",
                       a->scene, img.width, img.height, r.spp, scene->integrator()->pluginName(),
                       r.seconds, loadSec, sps, r.accumulator.invalidSamples(), out);
            return int(kOk);
        };
    });
}

TESSERA_COMMAND(10, addRenderCommand);

}  // namespace tessera::cli
