// `tessera submit`: send a scene to the farm. Only the XML and the files it references are
// hashed and offered, and only what the coordinator lacks is uploaded.
#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <pugixml.hpp>

#include "farm_client.h"
#include "interrupt.h"
#include "plot.h"
#include "resolution.h"
#include "tessera/digest.h"
#include "tessera/error.h"
#include "tessera/farm/reference.h"
#include "tessera/filter_shape.h"
#include "tessera/image.h"
#include "tessera/render/camera/camera.h"
#include "tessera/render/filters/rfilter.h"
#include "tessera/render/scene/parser.h"
#include "tessera/render/scene/scene.h"

namespace tessera::cli {

namespace fs = std::filesystem;

namespace {

struct SubmitArgs {
    std::string scene, address, output, integrator, sampler, name, resolution, reference,
        cameraConvention = "nori";
    uint64_t spp = 0, passSpp = 0, seed = 0, maxSpp = 0;
    double targetError = 0;
    int tile = 0, priority = 0;  // tile 0: the coordinator's choice
    bool wait = false, noValidate = false, json = false;
    std::vector<std::string> requireTags;  // --require: only workers with all of them
};

struct LocalFile {
    std::string rel;   // path in the manifest, relative to the scene's folder
    std::string path;  // where it is here
    Digest digest;
    const std::string* bytes = nullptr;  // or its bytes, made here (the reference)
};

// What a scene needs from a light read of its XML when it is not parsed here.
struct SceneFacts {
    int width = 1280, height = 720;
    uint64_t spp = 1;
    std::string integrator;
    // The reconstruction filter, for the coordinator's check of every returned tile.
    bool filterKnown = false;
    v1::FilterFacts filter;
    // For the result's EXR header; unknown without a parse here (--no-validate).
    bool hasCamera = false;
    std::array<float, 16> worldToCamera{}, worldToNdc{};
};

// The filter's border, the extremes of its sample weights and whether it is importance
// sampled, as the coordinator also derives them from the scene file (filter_shape.h).
v1::FilterFacts filterFacts(const ReconstructionFilter& f) {
    const FilterBounds b = filterBounds(f.shape());
    v1::FilterFacts out;
    out.set_border(b.border);
    out.set_weight_min(b.weightMin);
    out.set_weight_max(b.weightMax);
    out.set_importance(b.importance);
    return out;
}

SceneFacts readFactsFromXml(const std::string& path) {
    pugi::xml_document doc;
    if (!doc.load_file(path.c_str()))
        throw SceneError(SourceLoc{path, 0, 0}, "not a valid XML file");
    SceneFacts f;
    if (auto n = doc.select_node("//camera/integer[@name='width']"))
        f.width = n.node().attribute("value").as_int();
    if (auto n = doc.select_node("//camera/integer[@name='height']"))
        f.height = n.node().attribute("value").as_int();
    if (auto n = doc.select_node("//sampler/integer[@name='sampleCount']"))
        f.spp = n.node().attribute("value").as_ullong();
    if (auto n = doc.select_node("/scene/integrator"))
        f.integrator = n.node().attribute("type").value();
    return f;
}

std::string manifestPath(const fs::path& file, const fs::path& sceneDir) {
    fs::path rel = fs::weakly_canonical(file).lexically_relative(fs::weakly_canonical(sceneDir));
    if (rel.empty() || *rel.begin() == "..")
        throw FarmError(kUsage, fmt::format("{} lies outside the scene's folder {}; the farm ships "
                                            "only files inside it",
                                            file.string(), sceneDir.string()));
    return rel.generic_string();
}

void upload(FarmClient& fc, const std::vector<const LocalFile*>& files) {
    v1::UploadBlobsReply rep;
    auto ctx = FarmClient::context(600);
    auto writer = fc.stub().UploadBlobs(ctx.get(), &rep);
    std::string buf(1 << 20, '\0');
    for (const LocalFile* f : files) {
        if (f->bytes) {
            for (uint64_t off = 0; off < f->bytes->size() || off == 0; off += buf.size()) {
                v1::UploadBlobsRequest msg;
                *msg.mutable_digest() = farm::toProto(f->digest);
                msg.set_data(f->bytes->substr(off, buf.size()));
                if (!writer->Write(msg)) break;
            }
            continue;
        }
        std::ifstream in(f->path, std::ios::binary);
        if (!in) throw FarmError(kFailed, fmt::format("cannot read {}", f->path));
        uint64_t sent = 0;
        do {
            in.read(buf.data(), std::streamsize(buf.size()));
            size_t n = size_t(in.gcount());
            v1::UploadBlobsRequest msg;
            *msg.mutable_digest() = farm::toProto(f->digest);
            msg.set_data(buf.substr(0, n));
            sent += n;
            if (!writer->Write(msg)) break;
        } while (in && sent < f->digest.size);
        if (sent != f->digest.size)
            throw FarmError(kFailed,
                            fmt::format("{} changed while it was being uploaded", f->path));
    }
    writer->WritesDone();
    fc.check(writer->Finish(), "UploadBlobs");
}

// The scene's facts from a parse here: it catches a broken scene (a missing mesh, a typo)
// before anything is uploaded, with the file:line:col of the problem.
SceneFacts parseFacts(const SubmitArgs& a, int resW, int resH) {
    ParseOptions po;
    po.integratorOverride = a.integrator;
    po.samplerOverride = a.sampler;
    po.cameraConvention = *parseCameraConvention(a.cameraConvention);
    po.sampleCountOverride = uint32_t(a.spp);
    po.widthOverride = resW;
    po.heightOverride = resH;
    po.factsOnly = true;  // the workers build its BVH, not the client
    auto scene = loadScene(a.scene, po);
    SceneFacts facts;
    facts.width = scene->camera()->width();
    facts.height = scene->camera()->height();
    facts.spp = scene->sampler()->sampleCount();
    facts.integrator = scene->integrator()->pluginName();
    facts.filterKnown = true;
    facts.filter = filterFacts(*scene->camera()->filter());
    facts.hasCamera = scene->camera()->headerMatrices(facts.worldToCamera, facts.worldToNdc);
    return facts;
}

SceneFacts readSceneFacts(const SubmitArgs& a, int resW, int resH) {
    SceneFacts facts;
    try {
        if (a.noValidate) {
            facts = readFactsFromXml(a.scene);
            if (resW > 0) facts.width = resW, facts.height = resH;
        } else {
            facts = parseFacts(a, resW, resH);
        }
    } catch (const Error& e) {
        throw FarmError(kUsage, fmt::format("the scene cannot be submitted: {}", e.what()));
    }
    if (resW > 0) {
        auto [sw, sh] = sceneImageSize(a.scene);
        if (std::string w = aspectWarning(sw, sh, resW, resH); !w.empty())
            std::fprintf(stderr, "tessera: warning: %s\n", w.c_str());
    }
    if (!a.integrator.empty()) facts.integrator = a.integrator;
    return facts;
}

// The files of the job: the manifest's (the scene first), and the blobs to offer, which are
// those plus the reference. Filled in place: the reference's entry points at referenceBytes.
struct SceneFiles {
    std::vector<LocalFile> files;
    uint64_t totalBytes = 0;
    std::string referenceBytes;
    std::vector<LocalFile> blobs;
};

void listSceneFiles(const SubmitArgs& a, SceneFiles& out) {
    const fs::path scenePath(a.scene);
    const fs::path sceneDir =
        scenePath.parent_path().empty() ? fs::path(".") : scenePath.parent_path();
    out.files.push_back({scenePath.filename().generic_string(), a.scene, {}});
    for (const std::string& f : listReferencedFiles(a.scene)) {
        if (!fs::is_regular_file(f))
            throw FarmError(kUsage,
                            fmt::format("the scene references {}, which does not exist", f));
        out.files.push_back({manifestPath(f, sceneDir), f, {}});
    }
    for (auto& f : out.files) {
        f.digest = digestOfFile(f.path);
        out.totalBytes += f.digest.size;
    }
}

// The reference goes up as a blob of its own, in the tile format the coordinator reads
// safely; it is not in the manifest, so no worker ever fetches it.
void addReferenceBlob(const SubmitArgs& a, const SceneFacts& facts, SceneFiles& out) {
    out.blobs = out.files;
    if (a.reference.empty()) return;
    Image ref;
    try {
        ref = readExr(a.reference);
    } catch (const Error& e) {
        throw FarmError(kUsage, fmt::format("--reference: {}", e.what()));
    }
    if (ref.width != facts.width || ref.height != facts.height)
        throw FarmError(kUsage,
                        fmt::format("--reference {} is {}x{}; the scene renders {}x{}", a.reference,
                                    ref.width, ref.height, facts.width, facts.height));
    out.referenceBytes = farm::encodeReference(ref);
    out.blobs.push_back({"", a.reference, digestOf(out.referenceBytes), &out.referenceBytes});
}

// Offers every blob and uploads those the coordinator lacks.
void uploadMissing(FarmClient& fc, const SceneFiles& sf) {
    v1::FindMissingBlobsRequest fr;
    for (auto& f : sf.blobs) *fr.add_digests() = farm::toProto(f.digest);
    v1::FindMissingBlobsReply missing;
    {
        auto ctx = FarmClient::context(10);
        fc.check(fc.stub().FindMissingBlobs(ctx.get(), fr, &missing), "FindMissingBlobs");
    }
    std::vector<const LocalFile*> toSend;
    uint64_t sendBytes = 0;
    for (const auto& m : missing.missing())
        for (auto& f : sf.blobs)
            if (f.digest == farm::fromProto(m)) {
                // One scene may name the same bytes under two paths: send them once.
                bool dup = false;
                for (auto* s : toSend) dup |= s->digest == f.digest;
                if (!dup) {
                    toSend.push_back(&f);
                    sendBytes += f.digest.size;
                }
                break;
            }
    if (!toSend.empty()) upload(fc, toSend);
    std::fprintf(stderr, "uploaded %zu of %zu files (%llu of %llu bytes)\n", toSend.size(),
                 sf.files.size(), (unsigned long long)sendBytes, (unsigned long long)sf.totalBytes);
}

v1::SubmitJobRequest jobRequest(const SubmitArgs& a, const SceneFacts& facts,
                                const SceneFiles& sf) {
    uint64_t spp = a.spp ? a.spp : facts.spp;
    // With a target error the sample count is a cap: --max-spp, else the scene's.
    if (a.targetError > 0 && a.maxSpp) spp = a.maxSpp;
    v1::SubmitJobRequest sr;
    v1::JobSpec* s = sr.mutable_spec();
    s->set_name(a.name);
    v1::SceneManifest* m = s->mutable_manifest();
    for (size_t i = 0; i < sf.files.size(); ++i) {
        v1::SceneFile* f = i == 0 ? m->mutable_scene() : m->add_files();
        f->set_path(sf.files[i].rel);
        *f->mutable_digest() = farm::toProto(sf.files[i].digest);
    }
    s->set_width(facts.width);
    s->set_height(facts.height);
    s->set_spp(spp);
    s->set_seed(a.seed);
    s->set_tile_size(a.tile);
    s->set_pass_spp(a.passSpp);
    s->set_integrator(a.integrator);
    s->set_sampler(a.sampler);
    s->set_integrator_name(facts.integrator);
    s->set_camera_convention(a.cameraConvention);
    s->set_priority(a.priority);
    for (const std::string& t : a.requireTags) s->add_require_tags(t);
    s->set_target_error(a.targetError);
    if (facts.filterKnown) *s->mutable_filter() = facts.filter;
    if (facts.hasCamera)
        for (size_t i = 0; i < 16; ++i) {
            s->add_world_to_camera(facts.worldToCamera[i]);
            s->add_world_to_ndc(facts.worldToNdc[i]);
        }
    if (!a.reference.empty()) {
        *s->mutable_reference() = farm::toProto(sf.blobs.back().digest);
        s->set_reference_name(fs::path(a.reference).filename().string());
    }
    return sr;
}

std::string submitJob(FarmClient& fc, const v1::SubmitJobRequest& sr) {
    v1::SubmitJobReply rep;
    auto ctx = FarmClient::context(30);
    fc.check(fc.stub().SubmitJob(ctx.get(), sr, &rep), "SubmitJob");
    return rep.job_id();
}

std::string doneSppText(const v1::JobInfo& fin) {
    if (!(fin.target_error() > 0)) return fmt::format("{} spp", fin.spp());
    return fmt::format("{:.1f} spp mean ({}–{}), estimated relMSE {:.3g} ({}) for target {:.3g}",
                       double(fin.samples_total()) / (double(fin.width()) * fin.height()),
                       fin.spp_reached(), fin.spp_max_reached(), fin.error_estimate(),
                       reliabilityText(fin.error_estimate_reliability()), fin.target_error());
}

// Waits for the job and writes its results beside each other: the image, its PNG, the log
// and, with a reference, the log's plot.
int waitAndFetch(const SubmitArgs& a, FarmClient& fc, const std::string& id) {
    // The job belongs to the farm now: leaving the wait leaves it running.
    onInterrupt(
        fmt::format("job {} goes on without this command: `tessera watch {}` follows "
                    "it, `tessera fetch {} -o OUT.exr` gets the image once it is done, "
                    "`tessera cancel {}` stops it",
                    id, id, id, id));
    v1::JobInfo fin = watchWithProgress(fc, id);
    int code = exitForJob(fin);
    if (code != kOk) {
        if (a.json) std::printf("%s\n", farm::jobJson(fin).dump(2).c_str());
        return code;
    }
    std::string out = a.output;
    if (out.empty()) out = fs::path(a.scene).filename().replace_extension(".exr").string();
    fc.fetch(id, false, v1::RESULT_FORMAT_EXR, out);
    std::string png = fs::path(out).replace_extension(".png").string();
    fc.fetch(id, false, v1::RESULT_FORMAT_PNG, png);
    // Beside the image, as `tessera render` writes it: the job's error against time.
    const std::string log = logPathBeside(out);
    fc.fetchLog(id, log, fs::path(out).filename().string());
    // With a reference the log has the true error: its plot beside it, as `tessera report`'s.
    std::string plot, plotPng;
    if (!a.reference.empty())
        if (plotPng = writeLogPlot(log); !plotPng.empty()) plot = ", plot " + plotPng;
    if (a.json) {
        // The job as /api/ has it, and the files this command wrote.
        nlohmann::json o = farm::jobJson(fin);
        o["output"] = out;
        o["png"] = png;
        o["log"] = log;
        o["plot"] = plotPng.empty() ? nlohmann::json() : nlohmann::json(plotPng);
        std::printf("%s\n", o.dump(2).c_str());
    }
    const std::string sppText = doneSppText(fin);
    std::fprintf(stderr, "%s: done, %ux%u %s %s in %.2fs -> %s (log %s%s)\n", id.c_str(),
                 fin.width(), fin.height(), sppText.c_str(), fin.integrator_name().c_str(),
                 fin.render_seconds(), out.c_str(), log.c_str(), plot.c_str());
    return kOk;
}

int submit(const SubmitArgs& a) {
    int resW = 0, resH = 0;
    if (!a.resolution.empty()) parseResolution(a.resolution, resW, resH);
    const SceneFacts facts = readSceneFacts(a, resW, resH);
    SceneFiles sf;
    listSceneFiles(a, sf);
    addReferenceBlob(a, facts, sf);

    FarmClient fc(a.address);
    uploadMissing(fc, sf);
    const std::string id = submitJob(fc, jobRequest(a, facts, sf));
    if (a.json && !a.wait)
        std::printf("%s\n", farm::jobJson(fc.getJob(id)).dump(2).c_str());
    else if (!a.json)
        std::printf("%s\n", id.c_str());
    std::fflush(stdout);
    if (!a.wait) return kOk;
    return waitAndFetch(a, fc, id);
}

}  // namespace

static void addSubmitCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<SubmitArgs>();
    CLI::App* c = app.add_subcommand(
        "submit",
        "Send a scene to a farm (only the files the coordinator lacks are uploaded); "
        "prints the job id");
    c->add_option("scene", a->scene, "Scene XML file (Nori format)")
        ->required()
        ->check(CLI::ExistingFile);
    addCoordinatorOption(c, a->address);
    c->add_option("--spp", a->spp, "Samples per pixel (default: the scene's sampleCount)")
        ->check(positive());
    c->add_option("--resolution", a->resolution,
                  "Replace the camera's image size, WxH (e.g. 160x120)")
        ->check(checkResolution);
    c->add_option("--tile", a->tile,
                  "Tile size in pixels (default: 32, or up to 128 when the coordinator "
                  "finds units of the scene fast: see its --unit-seconds)")
        ->check(CLI::Range(1, 65536));
    c->add_option("--pass-spp", a->passSpp,
                  "Samples per pass (default: the coordinator sizes passes to its "
                  "--unit-seconds)")
        ->check(positive());
    c->add_option("--seed", a->seed, "Random seed");
    c->add_option("--integrator", a->integrator, "Replace the scene's integrator (Nori name)");
    c->add_option(
        "--sampler", a->sampler,
        "Replace the scene's sampler (independent, sobol, zsobol), keeping its sampleCount");
    addCameraConventionOption(c, a->cameraConvention);
    c->add_option("--priority", a->priority, "Higher runs first");
    c->add_option("--require", a->requireTags,
                  "Only workers started with this tag (--tags) render the job; repeatable or "
                  "comma-separated: a worker needs every one")
        ->delimiter(',');
    c->add_option("--target-error", a->targetError,
                  "Stop at this estimated relMSE: tiles get passes worst first (e.g. 1e-3)")
        ->check(positive());
    c->add_option("--max-spp", a->maxSpp,
                  "With --target-error: samples per pixel no tile exceeds (default: the "
                  "scene's sampleCount)")
        ->check(positive());
    c->add_option("--name", a->name, "Job name (default: the scene's file name)");
    c->add_option("--reference", a->reference,
                  "Reference EXR of the scene's size: the job's convergence log gets the true "
                  "relMSE and MSE of every row (uploaded, never sent to workers)")
        ->check(CLI::ExistingFile);
    c->add_flag("--wait", a->wait,
                "Wait with a progress bar and write the result (Ctrl-C leaves the job running)");
    c->add_flag("--json", a->json,
                "Print the job as JSON (as GET /api/jobs/ID) instead of its id; with --wait, "
                "the finished job");
    c->add_option("-o,--output", a->output,
                  "With --wait: output EXR (default: <scene>.exr; a PNG is written beside it)");
    c->add_flag("--no-validate", a->noValidate,
                "Do not parse the scene here (e.g. when the workers have plugins this client "
                "lacks); its size, spp and integrator are read from the XML");
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return submit(*a); }); }; });
}

TESSERA_COMMAND(20, addSubmitCommand);

}  // namespace tessera::cli
