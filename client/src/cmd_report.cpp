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
    double trainingSeconds = kNoValue;  // before its first record, within its times
    std::vector<ConvergenceRecord> records;
    ConvergenceLog asLog() const {
        ConvergenceLog l;
        l.records = records;
        return l;
    }
};

void addReportOptions(CLI::App* c, ReportArgs& a) {
    c->add_option("logs", a.logs,
                  "Convergence logs (OUT.convergence.csv), or ids of farm jobs whose logs are "
                  "fetched (from --coordinator)")
        ->required();
    c->add_option("-o,--output", a.outDir, "Output folder")->required();
    addCoordinatorOption(c, a.address);
    c->add_option("--reference", a.reference,
                  "Reference EXR: true relMSE of each log's final image (named in the log)")
        ->check(CLI::ExistingFile);
    c->add_option("--time", a.time,
                  "Time of the equal-time comparison (default: the shortest "
                  "curve's last point)")
        ->check(positive());
    c->add_option("--target", a.target, "relMSE for the time-to-error column")->check(positive());
    c->add_flag("--no-plot", a.noPlot, "Do not draw convergence.png and convergence.svg");
}

// Curves: one per (log, curve column), so a merged convergence.csv reads back.
std::vector<Curve> readCurves(const ReportArgs& a) {
    std::vector<Curve> curves;
    std::map<std::string, int> seen;
    for (const std::string& p : resolveLogs(a)) {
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
                cv.trainingSeconds = log.meta.trainingSeconds;
                cv.logPath = p;
                if (!log.meta.image.empty())
                    cv.image = (fs::path(p).parent_path() / log.meta.image).string();
                curves.push_back(cv);
            }
            curves[idx[key]].records.push_back(r);
        }
        if (log.records.empty()) fmt::print(stderr, "tessera: warning: {} has no records yet\n", p);
    }
    return curves;
}

// DIR/convergence.csv: every curve in one log; returns its path.
std::string writeMergedCsv(const ReportArgs& a, const std::vector<Curve>& curves) {
    std::string csvPath = (fs::path(a.outDir) / "convergence.csv").string();
    std::ofstream o(csvPath);
    if (!o) throwError("cannot write {}", csvPath);
    o << "# tessera convergence log v1\n# source=report\n" << convergenceCsvHeader() << "\n";
    for (auto& cv : curves) {
        ConvergenceMeta m;
        m.label = cv.name;
        m.integrator = cv.integrator;
        for (auto& r : cv.records) o << convergenceCsvLine(m, r) << "\n";
    }
    return csvPath;
}

// Each curve's error points, and the time of the equal-time comparison: --time, else the
// latest time every curve reached.
struct CurvePoints {
    std::vector<std::vector<CurvePoint>> pts;
    std::vector<bool> trueErr;
    double tEq = 0;
    bool anyPts = false;
};

CurvePoints curvePointsOf(const ReportArgs& a, const std::vector<Curve>& curves) {
    CurvePoints c;
    c.tEq = a.time;
    for (auto& cv : curves) {
        bool t = false;
        c.pts.push_back(curvePoints(cv.asLog(), &t));
        c.trueErr.push_back(t);
        if (!c.pts.back().empty()) {
            c.anyPts = true;
            if (a.time <= 0)
                c.tEq = c.tEq > 0 ? std::min(c.tEq, c.pts.back().back().seconds)
                                  : c.pts.back().back().seconds;
        }
    }
    return c;
}

// The --reference image, with its own noise when its halves are beside it.
struct Reference {
    std::optional<Image> image;
    double self = kNoValue;
};

Reference readReference(const ReportArgs& a) {
    Reference r;
    if (!a.reference.empty()) {
        r.image = readExr(a.reference);
        r.self = referenceSelfRelMSE(a.reference);
    }
    return r;
}

// The summary table, and the smallest errors measured against each reference (for the
// warnings about a reference's own noise).
struct SummaryTable {
    std::string md;
    double smallestVsArg = INFINITY;                 // against --reference
    std::map<std::string, double> smallestVsLogRef;  // per reference named in logs
};

std::string tableHeader(const ReportArgs& a, double tEq, bool withRef) {
    std::string md;
    md +=
        "| curve | scene | error | passes | spp | seconds | final relMSE | "
        "relMSE at " +
        fmt::format("{:.3g}", tEq) + " s | time to " + fmt::format("{:.0e}", a.target) +
        " (s) | efficiency 1/(relMSE·s) | "
        "slope | final estimated relMSE |";
    if (withRef) md += " final vs --reference |";
    md += "\n|---|---|---|---|---|---|---|---|---|---|---|---|";
    if (withRef) md += "---|";
    md += "\n";
    return md;
}

// One curve's row of the table.
void addTableRow(const ReportArgs& a, const Curve& cv, const std::vector<CurvePoint>& p,
                 bool trueErr, double tEq, const Reference& ref, SummaryTable& t) {
    const ConvergenceRecord& last = cv.records.back();
    std::optional<double> finalErr, eff, slope;
    if (!p.empty()) {
        finalErr = p.back().error;
        eff = 1.0 / (p.back().error * p.back().seconds);
        if (trueErr && !cv.reference.empty()) {
            double& m = t.smallestVsLogRef.try_emplace(cv.reference, INFINITY).first->second;
            for (auto& q : p) m = std::min(m, q.error);
        }
        // The first pass carries start-up costs (threads, caches): leave it out
        // of the fit when there is enough left.
        std::vector<CurvePoint> fit(p.size() >= 3 ? p.begin() + 1 : p.begin(), p.end());
        slope = fitLogLogSlope(fit);
    }
    // The live estimate beside the true error: how far it can be trusted.
    std::optional<double> lastEst;
    int lastReliable = -1;
    for (const ConvergenceRecord& r : cv.records)
        if (hasValue(r.estRelMSE)) lastEst = r.estRelMSE, lastReliable = r.estReliable;
    std::string estCol = fmtG(lastEst, "{:.4g}");
    if (lastEst && lastReliable == 0) estCol += " (not reliable)";
    std::string refCol;
    if (ref.image) {
        if (!cv.image.empty() && fs::exists(cv.image)) {
            double e = compareImages(readExr(cv.image), *ref.image).relmse;
            refCol = fmt::format(" {:.4g} |", e);
            t.smallestVsArg = std::min(t.smallestVsArg, e);
        } else {
            refCol = " (image not found) |";
        }
    }
    t.md += fmt::format("| {} | {} | {} | {} | {:.1f} | {:.3g} | {} | {} | {} | {} | {} | {} |{}\n",
                        cv.name, cv.scene,
                        p.empty() ? "none"
                        : trueErr ? "true"
                                  : "estimated",
                        cv.records.size(), last.spp, last.seconds, fmtG(finalErr, "{:.4g}"),
                        fmtG(errorAtTime(p, tEq), "{:.4g}"), fmtG(timeToError(p, a.target)),
                        fmtG(eff, "{:.4g}"), fmtG(slope, "{:.2f}"), estCol, refCol);
}

SummaryTable summaryTable(const ReportArgs& a, const std::vector<Curve>& curves,
                          const CurvePoints& cp, const Reference& ref) {
    SummaryTable t;
    t.md = tableHeader(a, cp.tEq, bool(ref.image));
    for (size_t i = 0; i < curves.size(); ++i)
        addTableRow(a, curves[i], cp.pts[i], cp.trueErr[i], cp.tEq, ref, t);
    return t;
}

// The notes under the table: what 'error' means, each reference's own noise, and a warning
// for a reference too noisy for the errors measured against it.
std::string tableNotes(const ReportArgs& a, const std::vector<Curve>& curves, const Reference& ref,
                       const SummaryTable& t) {
    std::string notes;
    notes +=
        "\n'error' says whether a curve's relMSE is against a reference (true) or the "
        "live estimate from the passes (estimated); '–' means not reached or outside "
        "the curve.\n";
    if (t.md.find("(not reliable)") != std::string::npos)
        notes +=
            "\nAn estimate marked '(not reliable)' is one the estimator could not trust yet "
            "(est_reliable 0 in its log; docs/convergence.md).\n";
    for (auto& cv : curves)
        if (hasValue(cv.trainingSeconds))
            notes += fmt::format(
                "\n{}{} trained for {:.3g} s before its first pass: its times include the "
                "training, its samples do not.\n",
                cv.name, cv.name == cv.integrator ? "" : " (" + cv.integrator + ")",
                cv.trainingSeconds);
    std::map<std::string, double> refs;
    for (auto& cv : curves)
        if (!cv.reference.empty()) refs[cv.reference] = cv.refSelf;
    for (auto& [name, self] : refs)
        notes += fmt::format(
            "\nReference used by the logs: {} (own noise, self-relMSE "
            "from its halves: {}).\n",
            name, hasValue(self) ? fmt::format("{:.3g}", self) : std::string("unknown, no halves"));
    if (ref.image)
        notes += fmt::format("\n--reference {}: self-relMSE {}.\n",
                             fs::path(a.reference).filename().string(),
                             hasValue(ref.self) ? fmt::format("{:.3g}", ref.self)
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
        if (t.smallestVsLogRef.count(name)) warn(name, self, t.smallestVsLogRef.at(name));
    if (ref.image) warn(fs::path(a.reference).filename().string(), ref.self, t.smallestVsArg);
    return notes;
}

// The plot, drawn here: SVG and PNG of the same layout. Returns the line that says where it
// went, or why there is none.
std::string drawPlot(const ReportArgs& a, const std::vector<Curve>& curves, const CurvePoints& cp) {
    const fs::path pngPath = fs::path(a.outDir) / "convergence.png";
    const fs::path svgPath = fs::path(a.outDir) / "convergence.svg";
    if (a.noPlot) return "plot skipped (--no-plot)";
    if (!cp.anyPts)
        return "plot skipped: no curve has an error value (a log needs 2 passes or a "
               "reference)";
    PlotSpec spec;
    for (size_t i = 0; i < curves.size(); ++i) {
        spec.curves.push_back(plotCurve(curves[i].name, cp.pts[i], cp.trueErr[i]));
        spec.curves.back().trainingSeconds = curves[i].trainingSeconds;
    }
    writePlot(spec, svgPath.string(), pngPath.string());
    return fmt::format("plot: {}, {}", pngPath.string(), svgPath.string());
}

int runReport(const ReportArgs& a) {
    std::vector<Curve> curves = readCurves(a);
    if (curves.empty()) throwError("the logs hold no records");
    fs::create_directories(a.outDir);
    const std::string csvPath = writeMergedCsv(a, curves);
    const CurvePoints cp = curvePointsOf(a, curves);
    const Reference ref = readReference(a);
    const SummaryTable table = summaryTable(a, curves, cp, ref);
    const std::string notes = tableNotes(a, curves, ref, table);
    const std::string plotNote = drawPlot(a, curves, cp);
    bool plotted = plotNote.rfind("plot: ", 0) == 0;
    std::string summary = "# Convergence report\n\n";
    if (plotted) summary += "![relMSE against seconds](convergence.png)\n\n";
    summary += table.md + notes;
    if (!plotted) summary += "\n" + plotNote + "\n";
    std::string mdPath = (fs::path(a.outDir) / "summary.md").string();
    std::ofstream(mdPath) << summary;
    fmt::print("{}{}\n{}\nwrote {}, {}\n", table.md, notes, plotNote, csvPath, mdPath);
    return int(kOk);
}
}  // namespace

static void addReportCommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<ReportArgs>();
    CLI::App* c = app.add_subcommand(
        "report", "Convergence report of render or job logs: CSV, summary table, log-log plot");
    addReportOptions(c, *a);
    c->callback([a, &run] { run = [a] { return runFarmCommand([a] { return runReport(*a); }); }; });
}

TESSERA_COMMAND(16, addReportCommand);

}  // namespace tessera::cli
