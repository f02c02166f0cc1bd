// `tessera report LOG|JOB... [--reference REF.exr] -o DIR`: convergence logs (of local renders
// or farm jobs, same format: docs/convergence.md) into DIR/convergence.csv, a summary table
// (printed and DIR/summary.md) and the log-log plot of error against time, which the program
// draws itself (plot.h) into DIR/convergence.png and DIR/convergence.svg. An argument that is
// not a file is a job id: its log (and its image, once done) is fetched into DIR/jobs/ and
// read like any other.
#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <optional>

#include "commands.h"
#include "farm_client.h"
#include "plot.h"
#include "tessera/convergence.h"
#include "tessera/error.h"
#include "tessera/image.h"

namespace tessera::cli {

namespace fs = std::filesystem;

namespace {
struct ReportArgs {
    std::vector<std::string> logs;
    std::string outDir, reference, address;
    double time = 0, target = 1e-3;
    bool noPlot = false;
};

std::string fmtG(std::optional<double> v, const char* f = "{:.3g}") {
    return v ? fmt::format(fmt::runtime(f), *v) : std::string("–");
}

// Job ids among `args` become logs fetched into DIR/jobs/ (with the final image beside, for
// --reference); files stay as they are.
std::vector<std::string> resolveLogs(const ReportArgs& a) {
    std::vector<std::string> out;
    std::unique_ptr<FarmClient> fc;
    for (const std::string& arg : a.logs) {
        if (fs::exists(arg)) {
            out.push_back(arg);
            continue;
        }
        if (arg.find('/') != std::string::npos || fs::path(arg).extension() == ".csv")
            throw FarmError(kUsage, fmt::format("{}: no such file", arg));
        if (!fc) fc = std::make_unique<FarmClient>(a.address);
        v1::JobInfo j = fc->getJob(arg);
        const fs::path dir = fs::path(a.outDir) / "jobs";
        const std::string image = arg + ".exr";
        fc->fetchLog(arg, (dir / (arg + ".convergence.csv")).string(), image);
        if (j.state() == v1::JOB_STATE_DONE)
            fc->fetch(arg, false, v1::RESULT_FORMAT_EXR, (dir / image).string());
        out.push_back((dir / (arg + ".convergence.csv")).string());
    }
    return out;
}

struct Curve {
    std::string name, integrator, scene, image, reference, logPath;
    double refSelf = kNoValue;
    std::vector<ConvergenceRecord> records;
    ConvergenceLog asLog() const {
        ConvergenceLog l;
        l.records = records;
        return l;
    }
};
}  // namespace

static void addReportCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<ReportArgs>();
    CLI::App* c = app.add_subcommand(
        "report", "Convergence report of render or job logs: CSV, summary table, log-log plot");
    c->add_option("logs", a->logs,
                  "Convergence logs (OUT.convergence.csv), or ids of farm jobs whose logs are "
                  "fetched (from --coordinator)")
        ->required();
    c->add_option("-o,--output", a->outDir, "Output folder")->required();
    addCoordinatorOption(c, a->address);
    c->add_option("--reference", a->reference,
                  "Reference EXR: true relMSE of each log's final image (named in the log)")
        ->check(CLI::ExistingFile);
    c->add_option("--time", a->time,
                  "Time of the equal-time comparison (default: the shortest "
                  "curve's last point)")
        ->check(positive());
    c->add_option("--target", a->target, "relMSE for the time-to-error column")->check(positive());
    c->add_flag("--no-plot", a->noPlot, "Do not draw convergence.png and convergence.svg");
    c->callback([a, &run] {
        run = [a] {
            return runFarmCommand([a] {
                // Curves: one per (log, curve column), so a merged convergence.csv reads back.
                std::vector<Curve> curves;
                std::map<std::string, int> seen;
                for (const std::string& p : resolveLogs(*a)) {
                    ConvergenceLog log = readConvergenceLog(p);
                    std::map<std::string, size_t> idx;
                    for (auto& r : log.records) {
                        std::string key = r.curve.empty() ? log.meta.curveName() : r.curve;
                        if (!idx.count(key)) {
                            idx[key] = curves.size();
                            Curve cv;
                            cv.name = key.empty() ? fs::path(p).stem().string() : key;
                            if (seen[cv.name]++) cv.name += fmt::format(" ({})", seen[cv.name]);
                            cv.integrator = log.meta.integrator;
                            cv.scene = log.meta.scene;
                            cv.reference = log.meta.reference;
                            cv.refSelf = log.meta.referenceSelfRelMSE;
                            cv.logPath = p;
                            if (!log.meta.image.empty())
                                cv.image = (fs::path(p).parent_path() / log.meta.image).string();
                            curves.push_back(cv);
                        }
                        curves[idx[key]].records.push_back(r);
                    }
                    if (log.records.empty())
                        fmt::print(stderr, "tessera: warning: {} has no records yet\n", p);
                }
                if (curves.empty()) throwError("the logs hold no records");
                fs::create_directories(a->outDir);

                // The merged CSV.
                std::string csvPath = (fs::path(a->outDir) / "convergence.csv").string();
                {
                    std::ofstream o(csvPath);
                    if (!o) throwError("cannot write {}", csvPath);
                    o << "# tessera convergence log v1\n# source=report\n"
                      << convergenceCsvHeader() << "\n";
                    for (auto& cv : curves) {
                        ConvergenceMeta m;
                        m.label = cv.name;
                        m.integrator = cv.integrator;
                        for (auto& r : cv.records) o << convergenceCsvLine(m, r) << "\n";
                    }
                }

                // Equal time: the latest time every curve reached.
                std::vector<std::vector<CurvePoint>> pts;
                std::vector<bool> trueErr;
                double tEq = a->time;
                bool anyPts = false;
                for (auto& cv : curves) {
                    bool t = false;
                    pts.push_back(curvePoints(cv.asLog(), &t));
                    trueErr.push_back(t);
                    if (!pts.back().empty()) {
                        anyPts = true;
                        if (a->time <= 0)
                            tEq = tEq > 0 ? std::min(tEq, pts.back().back().seconds)
                                          : pts.back().back().seconds;
                    }
                }

                std::optional<Image> ref;
                double refSelf = kNoValue;
                if (!a->reference.empty()) {
                    ref = readExr(a->reference);
                    refSelf = referenceSelfRelMSE(a->reference);
                }

                std::string md;
                md +=
                    "| curve | scene | error | passes | spp | seconds | final relMSE | "
                    "relMSE at " +
                    fmt::format("{:.3g}", tEq) + " s | time to " +
                    fmt::format("{:.0e}", a->target) +
                    " (s) | efficiency 1/(relMSE·s) | "
                    "slope | final estimated relMSE |";
                if (ref) md += " final vs --reference |";
                md += "\n|---|---|---|---|---|---|---|---|---|---|---|---|";
                if (ref) md += "---|";
                md += "\n";
                double smallestVsArg = INFINITY;                 // against --reference
                std::map<std::string, double> smallestVsLogRef;  // per reference named in logs
                for (size_t i = 0; i < curves.size(); ++i) {
                    auto& cv = curves[i];
                    auto& p = pts[i];
                    const ConvergenceRecord& last = cv.records.back();
                    std::optional<double> finalErr, eff, slope;
                    if (!p.empty()) {
                        finalErr = p.back().error;
                        eff = 1.0 / (p.back().error * p.back().seconds);
                        if (trueErr[i] && !cv.reference.empty()) {
                            double& m =
                                smallestVsLogRef.try_emplace(cv.reference, INFINITY).first->second;
                            for (auto& q : p) m = std::min(m, q.error);
                        }
                        // The first pass carries start-up costs (threads, caches): leave it out
                        // of the fit when there is enough left.
                        std::vector<CurvePoint> fit(p.size() >= 3 ? p.begin() + 1 : p.begin(),
                                                    p.end());
                        slope = fitLogLogSlope(fit);
                    }
                    // The live estimate beside the true error: how far it can be trusted.
                    std::optional<double> lastEst;
                    for (const ConvergenceRecord& r : cv.records)
                        if (hasValue(r.estRelMSE)) lastEst = r.estRelMSE;
                    std::string refCol;
                    if (ref) {
                        if (!cv.image.empty() && fs::exists(cv.image)) {
                            double e = compareImages(readExr(cv.image), *ref).relmse;
                            refCol = fmt::format(" {:.4g} |", e);
                            smallestVsArg = std::min(smallestVsArg, e);
                        } else {
                            refCol = " (image not found) |";
                        }
                    }
                    md += fmt::format(
                        "| {} | {} | {} | {} | {:.1f} | {:.3g} | {} | {} | {} | {} | {} | {} |{}\n",
                        cv.name, cv.scene,
                        p.empty()    ? "none"
                        : trueErr[i] ? "true"
                                     : "estimated",
                        cv.records.size(), last.spp, last.seconds, fmtG(finalErr, "{:.4g}"),
                        fmtG(errorAtTime(p, tEq), "{:.4g}"), fmtG(timeToError(p, a->target)),
                        fmtG(eff, "{:.4g}"), fmtG(slope, "{:.2f}"), fmtG(lastEst, "{:.4g}"),
                        refCol);
                }
                std::string notes;
                notes +=
                    "\n'error' says whether a curve's relMSE is against a reference (true) or the "
                    "live estimate from the passes (estimated); '–' means not reached or outside "
                    "the curve.\n";
                std::map<std::string, double> refs;
                for (auto& cv : curves)
                    if (!cv.reference.empty()) refs[cv.reference] = cv.refSelf;
                for (auto& [name, self] : refs)
                    notes += fmt::format(
                        "\nReference used by the logs: {} (own noise, self-relMSE "
                        "from its halves: {}).\n",
                        name,
                        hasValue(self) ? fmt::format("{:.3g}", self)
                                       : std::string("unknown, no halves"));
                if (ref)
                    notes += fmt::format("\n--reference {}: self-relMSE {}.\n",
                                         fs::path(a->reference).filename().string(),
                                         hasValue(refSelf) ? fmt::format("{:.3g}", refSelf)
                                                           : std::string("unknown (no halves)"));
                // Each reference against the smallest error measured with it.
                auto warn = [&](const std::string& name, double self, double smallest) {
                    if (hasValue(self) && std::isfinite(smallest) && self > 0.01 * smallest)
                        notes += fmt::format(
                            "\nWARNING: the own noise of {} ({:.3g}) is above 1% of "
                            "the smallest error measured against it ({:.3g}).\n",
                            name, self, smallest);
                };
                for (auto& [name, self] : refs)
                    if (smallestVsLogRef.count(name)) warn(name, self, smallestVsLogRef[name]);
                if (ref) warn(fs::path(a->reference).filename().string(), refSelf, smallestVsArg);

                // The plot, drawn here: SVG and PNG of the same layout.
                std::string plotNote;
                const fs::path pngPath = fs::path(a->outDir) / "convergence.png";
                const fs::path svgPath = fs::path(a->outDir) / "convergence.svg";
                if (a->noPlot) {
                    plotNote = "plot skipped (--no-plot)";
                } else if (!anyPts) {
                    plotNote =
                        "plot skipped: no curve has an error value (a log needs 2 passes or a "
                        "reference)";
                } else {
                    PlotSpec spec;
                    for (size_t i = 0; i < curves.size(); ++i)
                        spec.curves.push_back(plotCurve(curves[i].name, pts[i], trueErr[i]));
                    writePlot(spec, svgPath.string(), pngPath.string());
                    plotNote = fmt::format("plot: {}, {}", pngPath.string(), svgPath.string());
                }
                bool plotted = plotNote.rfind("plot: ", 0) == 0;
                std::string summary = "# Convergence report\n\n";
                if (plotted) summary += "![relMSE against seconds](convergence.png)\n\n";
                summary += md + notes;
                if (!plotted) summary += "\n" + plotNote + "\n";
                std::string mdPath = (fs::path(a->outDir) / "summary.md").string();
                std::ofstream(mdPath) << summary;
                fmt::print("{}{}\n{}\nwrote {}, {}\n", md, notes, plotNote, csvPath, mdPath);
                return int(kOk);
            });
        };
    });
}

TESSERA_COMMAND(16, addReportCommand);

}  // namespace tessera::cli
