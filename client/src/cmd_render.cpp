// `tessera render`: render a scene on this machine, without a farm. Every render keeps a
// convergence log (docs/convergence.md): per merged pass the time, the samples and the error
// (estimated from the passes, and against a reference when given).
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <optional>

#include "commands.h"
#include "farm_client.h"
#include "interrupt.h"
#include "progress.h"
#include "resolution.h"
#include "tessera/convergence.h"
#include "tessera/error.h"
#include "tessera/image.h"
#include "tessera/job/job_image.h"
#include "tessera/render/render/adaptive.h"
#include "tessera/render/render/job_render.h"
#include "tessera/render/render/render.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera::cli {

namespace {
struct RenderArgs {
    std::string scene, output, integrator, sampler, resolution, cameraConvention = "nori";
    uint64_t spp = 0, passSpp = 0, seed = 0;
    int threads = 0, tile = 32;
    // Convergence.
    std::string log, reference, label;
    bool noLog = false, writeHalves = false, compactBvh = false;
    std::string core = "wavefront";
    double targetError = 0;
    uint64_t maxSpp = 0;
};

// Log records and the running summary, shared by the uniform and the adaptive render.
class ConvergenceTracker {
public:
    ConvergenceTracker(const RenderArgs& a, const std::string& out, const Scene& scene) {
        meta_.scene = std::filesystem::path(a.scene).filename().string();
        meta_.integrator = scene.integrator()->pluginName();
        meta_.label = a.label;
        if (!a.reference.empty()) {
            ref_ = readExr(a.reference);
            if (ref_->width != scene.camera()->width() || ref_->height != scene.camera()->height())
                throw UsageError(fmt::format("reference {} is {}x{}, the render is {}x{}",
                                             a.reference, ref_->width, ref_->height,
                                             scene.camera()->width(), scene.camera()->height()));
            meta_.reference = std::filesystem::path(a.reference).filename().string();
            meta_.referenceSelfRelMSE = referenceSelfRelMSE(a.reference);
        }
        if (!a.noLog) {
            logPath_ = a.log.empty() ? std::filesystem::path(out).replace_extension("").string() +
                                           ".convergence.csv"
                                     : a.log;
            namespace fs = std::filesystem;
            meta_.image =
                fs::relative(fs::absolute(out), fs::absolute(fs::path(logPath_)).parent_path())
                    .string();
            // An integrator that trains opens the log once training is over, so that its
            // header can say how long training took.
            if (!scene.integrator()->trainable()) openLog();
        }
        cpu0_ = processCpuSeconds();
    }

    // After each training iteration: `seconds` that iteration took.
    void addTraining(double seconds) {
        meta_.trainingSeconds =
            (hasValue(meta_.trainingSeconds) ? meta_.trainingSeconds : 0) + seconds;
    }
    // Opens the log if it is to be written and is not yet (idempotent).
    void openLog() {
        if (!logPath_.empty() && !writer_.isOpen()) writer_.open(logPath_, meta_);
    }

    void record(size_t pass, double seconds, const job::JobImage& est) {
        openLog();
        const Accumulator& acc = est.accumulator();
        ConvergenceRecord r;
        r.pass = pass;
        r.seconds = seconds;
        r.cpuSeconds = processCpuSeconds() - cpu0_;
        r.samples = acc.totalSamples();
        size_t px = size_t(acc.width()) * acc.height();
        r.spp = double(r.samples) / double(px);
        uint32_t mn = UINT32_MAX;
        for (uint32_t c : acc.counts()) mn = std::min(mn, c);
        r.sppMin = mn;
        // The estimate and its reliability from one pass over the image's pixels.
        const ErrorEstimator::RegionEstimate e = est.regionEstimate(est.image());
        r.estRelMSE = e.relMSE;
        reliability_ = e.reliability();
        r.estReliable = hasValue(r.estRelMSE) && reliability_ == Reliability::Reliable;
        r.invalidSamples = acc.invalidSamples();
        if (ref_) {
            ImageDiff d = compareImages(est.resolve(), *ref_);
            r.relMSE = d.relmse;
            r.mse = d.mse;
        }
        last_ = r;
        if (writer_.isOpen()) writer_.append(r);
    }

    const ConvergenceRecord& last() const { return last_; }
    // "estimated relMSE 0.0123 (reliable)", or "(not reliable: " and why; `precision` digits.
    std::string estimateText(int precision = 4) const {
        if (!hasValue(last_.estRelMSE)) return "estimated relMSE n/a (needs 2 passes)";
        return fmt::format("estimated relMSE {:.{}g} ({})", last_.estRelMSE, precision,
                           reliabilityText(farm::toProto(reliability_)));
    }
    const ConvergenceMeta& meta() const { return meta_; }
    std::string logPath() const { return writer_.isOpen() ? writer_.path() : std::string(); }

    void printSummary() const {
        std::string s = fmt::format("  convergence: {}", estimateText());
        if (hasValue(meta_.trainingSeconds))
            s = fmt::format("  training: {:.2f}s before the first pass (in the render time)\n{}",
                            meta_.trainingSeconds, s);
        if (hasValue(last_.relMSE))
            s += fmt::format(", true relMSE {} (MSE {:.4g}) vs {}", fmtErr(last_.relMSE), last_.mse,
                             meta_.reference);
        if (hasValue(meta_.referenceSelfRelMSE))
            s += fmt::format(", reference self-relMSE {:.3g}", meta_.referenceSelfRelMSE);
        if (writer_.isOpen()) s += fmt::format("; log {}", writer_.path());
        fmt::print("{}\n", s);
        if (hasValue(meta_.referenceSelfRelMSE) && hasValue(last_.relMSE) &&
            meta_.referenceSelfRelMSE > 0.01 * last_.relMSE)
            fmt::print(stderr,
                       "tessera: warning: the reference's own noise ({:.3g}) is above 1% of the "
                       "error measured ({:.3g}); render it with more samples\n",
                       meta_.referenceSelfRelMSE, last_.relMSE);
    }

private:
    using Reliability = ErrorEstimator::Reliability;
    std::string logPath_;  // empty: no log
    static std::string fmtErr(double e) {
        return hasValue(e) ? fmt::format("{:.4g}", e) : std::string("n/a (needs 2 passes)");
    }
    ConvergenceMeta meta_;
    ConvergenceLogWriter writer_;
    std::optional<Image> ref_;
    ConvergenceRecord last_;
    Reliability reliability_ = Reliability::TooFewGroups;  // after the last record
    double cpu0_ = 0;
};

void addRenderOptions(CLI::App* c, RenderArgs& a) {
    c->add_option("scene", a.scene, "Scene XML file (Nori format)")
        ->required()
        ->check(CLI::ExistingFile);
    c->add_option("-o,--output", a.output, "Output EXR (default: the scene's name, .exr)");
    c->add_option("--spp", a.spp, "Samples per pixel (default: the scene's sampleCount)")
        ->check(positive());
    c->add_option("--pass-spp", a.passSpp, "Samples per pass (default: about 8 passes)")
        ->check(positive());
    c->add_option("--threads", a.threads, "Render threads (default: all cores)")
        ->check(CLI::Range(0, 4096));
    c->add_option("--seed", a.seed, "Random seed");
    c->add_option("--tile", a.tile, "Tile size in pixels")->check(positive());
    c->add_option("--integrator", a.integrator, "Replace the scene's integrator (Nori name)");
    c->add_option(
        "--sampler", a.sampler,
        "Replace the scene's sampler (independent, sobol, zsobol), keeping its sampleCount");
    addCameraConventionOption(c, a.cameraConvention);
    c->add_option("--render-core", a.core,
                  "Path tracers run on the wavefront renderer (default) or, for comparison, "
                  "on the scalar loop of one path at a time")
        ->check(CLI::IsMember({"wavefront", "scalar"}));
    c->add_option("--log", a.log, "Convergence log CSV (default: OUT.convergence.csv)");
    c->add_flag("--no-log", a.noLog, "Do not write a convergence log");
    c->add_flag("--compact-bvh", a.compactBvh,
                "Compact BVH: about half its memory, slower tracing");
    c->add_option("--label", a.label, "Curve name in the log (default: the integrator)");
    c->add_option("--reference", a.reference, "Reference EXR: log the true error after every pass")
        ->check(CLI::ExistingFile);
    c->add_flag("--write-halves", a.writeHalves,
                "Also write OUT.half0.exr / OUT.half1.exr (first / second half of the passes), "
                "so that OUT.exr can serve as a reference whose own noise is known");
    c->add_option("--target-error", a.targetError,
                  "Render each tile until its estimated relMSE is below this (adaptive)")
        ->check(positive());
    c->add_option("--max-spp", a.maxSpp,
                  "With --target-error: samples per pixel cap (default: --spp or the scene's)")
        ->check(positive());
    c->add_option("--resolution", a.resolution,
                  "Replace the camera's image size, WxH (e.g. 160x120)")
        ->check(checkResolution);
}

void checkRenderArgs(const RenderArgs& a) {
    if (a.targetError > 0 && a.writeHalves)
        throw UsageError("--write-halves needs a uniform render, not --target-error");
    if (a.maxSpp > 0 && a.targetError <= 0) throw UsageError("--max-spp goes with --target-error");
}

std::string outputPath(const RenderArgs& a) {
    if (!a.output.empty()) return a.output;
    return std::filesystem::path(a.scene).filename().replace_extension(".exr").string();
}

// The scene's overrides; warns when a --resolution changes the scene's aspect ratio.
ParseOptions sceneOptions(const RenderArgs& a) {
    ParseOptions po;
    po.integratorOverride = a.integrator;
    po.samplerOverride = a.sampler;
    po.compactBvh = a.compactBvh;
    po.cameraConvention = *parseCameraConvention(a.cameraConvention);
    po.sampleCountOverride = uint32_t(a.spp);
    if (!a.resolution.empty()) {
        parseResolution(a.resolution, po.widthOverride, po.heightOverride);
        auto [sw, sh] = sceneImageSize(a.scene);
        if (std::string w = aspectWarning(sw, sh, po.widthOverride, po.heightOverride); !w.empty())
            fmt::print(stderr, "tessera: warning: {}\n", w);
    }
    return po;
}

RenderCore renderCore(const RenderArgs& a) {
    return a.core == "scalar" ? RenderCore::Scalar : RenderCore::Wavefront;
}

// What a render (uniform or adaptive) leaves to be written and reported.
struct RenderOutcome {
    Accumulator acc;
    double seconds = 0;
    uint64_t spp = 0;
    bool interrupted = false;
    bool nothingFinished = false;  // interrupted before the first pass was whole
    std::optional<Image> half0, half1;
    uint64_t half0Spp = 0;
    std::string adaptiveNote;
    std::optional<Image> adaptiveImage;  // density-normalised (error_estimator.h)
};

// An integrator that ended its training itself says so, and why.
void printTrainingEnd(const TrainingResult& t) {
    if (t.ended)
        fmt::print(stderr, "training: ended after {} of {} iterations: {}\n", t.iterations,
                   t.planned, t.why);
}

RenderOutcome renderToTarget(const RenderArgs& a, const Scene& scene, ConvergenceTracker& track,
                             const std::atomic<bool>& stop) {
    AdaptiveRenderOptions ao;
    ao.targetError = a.targetError;
    ao.maxSpp = a.maxSpp ? a.maxSpp : a.spp;
    ao.passSpp = a.passSpp;
    ao.seed = a.seed;
    ao.threads = a.threads;
    ao.core = renderCore(a);
    ao.tileSize = a.tile;
    ao.stop = &stop;
    ao.onTraining = [&](size_t k, uint64_t spp, double sec) {
        track.addTraining(sec);
        fmt::print(stderr, "training: iteration {} ({} spp) in {:.2f}s\n", k + 1, spp, sec);
    };
    ao.onPass = [&](size_t record, const job::JobImage& est, double sec) {
        track.record(record, sec, est);
        fmt::print(stderr, "\r{:.1f} spp on average, {}   ", track.last().spp,
                   track.estimateText());
    };
    AdaptiveRenderResult r = renderAdaptive(scene, ao);
    fmt::print(stderr, "\n");
    printTrainingEnd(r.training);
    // Every tile pass it merged is whole: all of them are kept.
    RenderOutcome o;
    o.interrupted = r.interrupted;
    o.acc = r.image.accumulator();
    o.adaptiveImage = r.image.resolve();
    o.seconds = r.seconds;
    o.spp = r.maxSpp;
    o.adaptiveNote = fmt::format(
        "  target relMSE {:.4g}: {} with passes of {} spp, {:.1f} spp on average and {} in the "
        "most refined tile ({} samples, {:.1f}% of a uniform {} spp)\n",
        a.targetError,
        r.reachedTarget ? "reached"
        : o.interrupted ? "NOT reached (interrupted)"
                        : "NOT reached (sample cap)",
        r.passSpp, track.last().spp, r.sppMax, r.totalSamples,
        100.0 * double(r.totalSamples) / (double(r.maxSpp) * o.acc.width() * o.acc.height()),
        r.maxSpp);
    return o;
}

RenderOutcome renderUniform(const RenderArgs& a, const Scene& scene, ConvergenceTracker& track,
                            const std::atomic<bool>& stop) {
    JobRenderOptions jo;
    jo.layout.spp = a.spp ? a.spp : scene.sampler()->sampleCount();
    jo.layout.passSpp = a.passSpp;
    jo.layout.tileSize = a.tile;
    jo.seed = a.seed;
    jo.threads = a.threads;
    jo.core = renderCore(a);
    jo.stop = &stop;
    jo.onTraining = [&](size_t k, uint64_t spp, double sec) {
        track.addTraining(sec);
        fmt::print(stderr, "training: iteration {} ({} spp) in {:.2f}s\n", k + 1, spp, sec);
    };
    const size_t nPasses = makePasses(jo.layout.spp, a.passSpp).size();
    if (a.writeHalves && nPasses < 2) throw UsageError("--write-halves needs at least 2 passes");
    double passSeconds = 0;  // at the end of the last finished pass
    std::optional<Accumulator> firstHalf;
    RenderOutcome o;
    ProgressBar bar("rendering");
    std::string estimate;  // after the last finished pass
    jo.onProgress = [&](size_t done, size_t total) {
        bar.update(double(done) / double(total), estimate);
    };
    // Every pass comes whole and in order (renderJob).
    jo.onPass = [&](size_t pass, const job::JobImage& est, double sec) {
        passSeconds = sec;
        track.record(pass, sec, est);
        estimate = track.estimateText(3);
        if (a.writeHalves && pass + 1 == nPasses / 2) {
            firstHalf = est.accumulator();
            o.half0Spp = firstHalf->counts().empty() ? 0 : firstHalf->counts()[0];
        }
    };
    JobRenderResult r = renderJob(scene, jo);
    bar.finish();
    printTrainingEnd(r.training);
    o.acc = r.image.accumulator();
    o.seconds = r.seconds;
    o.spp = r.book.sppReached();
    o.interrupted = r.interrupted;
    if (o.interrupted) {
        // The image is the finished passes'.
        o.seconds = passSeconds;
        o.nothingFinished = o.spp == 0;
    }
    if (a.writeHalves && !o.interrupted) {
        // The second half is what the later passes added.
        o.half0 = firstHalf->resolve();
        o.half1 = o.acc.since(*firstHalf).resolve();
    }
    return o;
}

ExrAttributes imageHeader(const RenderArgs& a, const Scene& scene, const RenderOutcome& o,
                          const ConvergenceTracker& track) {
    ExrAttributes meta{{"tessera.integrator", scene.integrator()->pluginName()},
                       {"tessera.spp", int(o.spp)},
                       {"tessera.seed", std::to_string(a.seed)},
                       {"tessera.renderSeconds", o.seconds},
                       {"renderTimeSeconds", float(o.seconds)},
                       {"tessera.invalidSamples", double(o.acc.invalidSamples())},
                       {"tessera.version", std::string(TESSERA_VERSION)},
                       {"tessera.scene", std::filesystem::path(a.scene).filename().string()}};
    Matrix44f worldToCamera, worldToNdc;
    if (scene.camera()->headerMatrices(worldToCamera, worldToNdc)) {
        meta["worldToCamera"] = worldToCamera;
        meta["worldToNDC"] = worldToNdc;
    }
    if (hasValue(track.last().estRelMSE)) {
        meta["tessera.estRelMSE"] = track.last().estRelMSE;
        // Never an estimate without whether it can be trusted.
        meta["tessera.estReliable"] = track.last().estReliable == 1 ? 1 : 0;
    }
    if (a.targetError > 0) {
        // Tiles differ in samples: the count per pixel is the mean they got, the cap
        // is said apart (as the farm's header does).
        const int mean = int(std::lround(track.last().spp));
        meta["tessera.targetError"] = a.targetError;
        meta["tessera.meanSpp"] = track.last().spp;
        meta["tessera.maxSpp"] = int(o.spp);
        meta["tessera.spp"] = mean;
        meta["samplesPerPixel"] = mean;
    } else {
        meta["samplesPerPixel"] = int(o.spp);
    }
    if (o.interrupted) meta["tessera.interrupted"] = 1;
    if (hasValue(track.meta().trainingSeconds))
        meta["tessera.trainingSeconds"] = track.meta().trainingSeconds;
    return meta;
}

// OUT.exr, its PNG preview and, with --write-halves, the two halves.
void writeImages(const std::string& out, const Image& img, const ExrAttributes& meta,
                 const RenderOutcome& o) {
    writeExr(out, img, meta);
    std::string png = std::filesystem::path(out).replace_extension(".png").string();
    writePng(png, img);
    if (o.half0) {
        ExrAttributes m0 = meta, m1 = meta;
        m0["tessera.spp"] = m0["samplesPerPixel"] = int(o.half0Spp);
        m1["tessera.spp"] = m1["samplesPerPixel"] = int(o.spp - o.half0Spp);
        writeExr(referenceHalfPath(out, 0), *o.half0, m0);
        writeExr(referenceHalfPath(out, 1), *o.half1, m1);
    }
}

int printRenderSummary(const RenderArgs& a, const std::string& out, const Image& img,
                       const Scene& scene, const RenderOutcome& o, double loadSec,
                       const ConvergenceTracker& track) {
    double sps = o.seconds > 0 ? double(o.acc.totalSamples()) / o.seconds : 0;
    fmt::print(
        "{}: {}x{} {} spp {} in {:.2f}s (load {:.2f}s), {:.3g} samples/s, {} invalid "
        "samples -> {}\n",
        a.scene, img.width, img.height, o.spp, scene.integrator()->pluginName(), o.seconds, loadSec,
        sps, o.acc.invalidSamples(), out);
    fmt::print("{}", o.adaptiveNote);
    track.printSummary();
    if (o.half0)
        fmt::print("  halves ({} + {} spp): {}, {}; self-relMSE of {} {:.3g}\n", o.half0Spp,
                   o.spp - o.half0Spp, referenceHalfPath(out, 0), referenceHalfPath(out, 1), out,
                   referenceSelfRelMSE(out));
    if (o.interrupted) {
        fmt::print(stderr,
                   "tessera: interrupted: {} holds what the finished passes rendered "
                   "({:.1f} spp)\n",
                   out, track.last().spp);
        return int(kInterrupted);
    }
    return int(kOk);
}

int runRender(const RenderArgs& a) {
    checkRenderArgs(a);
    const std::string out = outputPath(a);
    ParseOptions po = sceneOptions(a);
    auto t0 = std::chrono::steady_clock::now();
    auto scene = loadScene(a.scene, po);
    double loadSec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (auto dir = std::filesystem::path(out).parent_path(); !dir.empty())
        std::filesystem::create_directories(dir);
    ConvergenceTracker track(a, out, *scene);
    // Ctrl-C: no new tile starts, and what the finished passes hold is written.
    const std::atomic<bool>& stop = interruptFlag(
        "finishing the tiles in flight, then writing what the finished passes hold "
        "(Ctrl-C again quits at once)");
    RenderOutcome o = a.targetError > 0 ? renderToTarget(a, *scene, track, stop)
                                        : renderUniform(a, *scene, track, stop);
    if (o.nothingFinished) {
        std::string log = track.logPath();
        fmt::print(stderr, "tessera: no pass had finished: nothing written\n");
        if (!log.empty()) std::filesystem::remove(log);
        return int(kInterrupted);
    }
    track.openLog();  // a log with no record yet still gets its header
    Image img = o.adaptiveImage ? *o.adaptiveImage : o.acc.resolve();
    writeImages(out, img, imageHeader(a, *scene, o, track), o);
    return printRenderSummary(a, out, img, *scene, o, loadSec, track);
}
}  // namespace

static void addRenderCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<RenderArgs>();
    CLI::App* c = app.add_subcommand("render", "Render a scene locally to EXR (+ PNG preview)");
    addRenderOptions(c, *a);
    c->callback([a, &run] { run = [a] { return runRender(*a); }; });
}

TESSERA_COMMAND(10, addRenderCommand);

}  // namespace tessera::cli
