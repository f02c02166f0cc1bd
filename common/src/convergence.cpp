#include "tessera/convergence.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <map>
#include <sstream>

#include "tessera/error.h"

namespace tessera {

namespace {

// Names and labels go into CSV fields and `# key=value` lines: keep them on one line and
// free of the field separator.
std::string clean(std::string s) {
    for (char& ch : s)
        if (ch == ',' || ch == '\n' || ch == '\r') ch = ' ';
    return s;
}

std::string num(double v) { return hasValue(v) ? fmt::format("{:.10g}", v) : std::string(); }

const std::vector<std::string>& columns() {
    static const std::vector<std::string> c{
        "curve",   "integrator", "pass",   "seconds", "cpu_seconds",     "spp",         "spp_min",
        "samples", "est_relmse", "relmse", "mse",     "invalid_samples", "est_reliable"};
    return c;
}

}  // namespace

const char* convergenceCsvHeader() {
    static const std::string h = [] {
        std::string s;
        for (auto& c : columns()) s += (s.empty() ? "" : ",") + c;
        return s;
    }();
    return h.c_str();
}

std::string convergenceCsvLine(const ConvergenceMeta& m, const ConvergenceRecord& r) {
    return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{}", clean(m.curveName()),
                       clean(m.integrator), r.pass, num(r.seconds), num(r.cpuSeconds), num(r.spp),
                       num(r.sppMin), r.samples, num(r.estRelMSE), num(r.relMSE), num(r.mse),
                       r.invalidSamples,
                       r.estReliable < 0 ? ""
                       : r.estReliable   ? "1"
                                         : "0");
}

void ConvergenceLogWriter::open(const std::string& path, const ConvergenceMeta& meta) {
    if (auto dir = std::filesystem::path(path).parent_path(); !dir.empty())
        std::filesystem::create_directories(dir);
    out_.open(path, std::ios::trunc);
    if (!out_) throwError("cannot write the convergence log {}", path);
    path_ = path;
    meta_ = meta;
    out_ << "# tessera convergence log v1\n";
    out_ << "# source=" << clean(meta.source) << "\n";
    out_ << "# scene=" << clean(meta.scene) << "\n";
    out_ << "# integrator=" << clean(meta.integrator) << "\n";
    if (!meta.label.empty()) out_ << "# label=" << clean(meta.label) << "\n";
    if (!meta.image.empty()) out_ << "# image=" << clean(meta.image) << "\n";
    if (!meta.reference.empty()) out_ << "# reference=" << clean(meta.reference) << "\n";
    if (hasValue(meta.referenceSelfRelMSE))
        out_ << "# reference_self_relmse=" << num(meta.referenceSelfRelMSE) << "\n";
    if (hasValue(meta.trainingSeconds))
        out_ << "# training_seconds=" << num(meta.trainingSeconds) << "\n";
    out_ << convergenceCsvHeader() << "\n";
    out_.flush();
}

void ConvergenceLogWriter::append(const ConvergenceRecord& r) {
    if (!out_.is_open()) throwError("convergence log is not open");
    out_ << convergenceCsvLine(meta_, r) << "\n";
    out_.flush();
    if (!out_) throwError("cannot write the convergence log {}", path_);
}

namespace {

// A `# key=value` line into `meta` (unknown keys are ignored); returns whether the line is
// the log's first, `# tessera convergence log`.
bool readMetaLine(const std::string& line, ConvergenceMeta& meta) {
    if (line.rfind("# tessera convergence log", 0) == 0) return true;
    auto eq = line.find('=');
    if (eq == std::string::npos || line.size() < 3) return false;
    std::string k = line.substr(2, eq - 2), v = line.substr(eq + 1);
    if (k == "scene")
        meta.scene = v;
    else if (k == "integrator")
        meta.integrator = v;
    else if (k == "label")
        meta.label = v;
    else if (k == "source")
        meta.source = v;
    else if (k == "reference")
        meta.reference = v;
    else if (k == "image")
        meta.image = v;
    else if (k == "reference_self_relmse")
        meta.referenceSelfRelMSE = std::atof(v.c_str());
    else if (k == "training_seconds")
        meta.trainingSeconds = std::atof(v.c_str());
    return false;
}

// A CSV line's fields; a trailing comma ends in an empty one.
std::vector<std::string> splitFields(const std::string& line) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string x;
    while (std::getline(ss, x, ',')) f.push_back(x);
    if (!line.empty() && line.back() == ',') f.emplace_back();
    return f;
}

// One data line of a log, its fields named by the header's columns.
struct CsvRow {
    const std::vector<std::string>& f;
    const std::map<std::string, int>& col;  // column name -> field index
    const std::string& path;
    int lineNo;

    [[noreturn]] void fail(const std::string& what) const {
        throwError("{}:{}: {}", path, lineNo, what);
    }
    std::string get(const char* name) const {
        auto it = col.find(name);
        return it == col.end() ? std::string() : f[size_t(it->second)];
    }
    double dbl(const char* name) const {
        std::string s = get(name);
        if (s.empty()) return kNoValue;
        char* end = nullptr;
        double v = std::strtod(s.c_str(), &end);
        if (end == s.c_str() || *end != '\0')
            fail(fmt::format("column '{}': '{}' is not a number", name, s));
        return v;
    }
    uint64_t u64(const char* name) const {
        double v = dbl(name);
        return hasValue(v) ? uint64_t(v) : 0;
    }
    ConvergenceRecord record() const {
        ConvergenceRecord r;
        r.pass = u64("pass");
        r.seconds = dbl("seconds");
        if (!hasValue(r.seconds)) fail("the 'seconds' column is empty");
        r.cpuSeconds = dbl("cpu_seconds");
        r.spp = dbl("spp");
        r.sppMin = dbl("spp_min");
        r.samples = u64("samples");
        r.estRelMSE = dbl("est_relmse");
        r.relMSE = dbl("relmse");
        r.mse = dbl("mse");
        r.invalidSamples = u64("invalid_samples");
        if (col.count("est_reliable")) {
            const std::string s = get("est_reliable");
            if (!s.empty() && s != "0" && s != "1")
                fail(fmt::format("column 'est_reliable': '{}' is not 0 or 1", s));
            r.estReliable = s.empty() ? -1 : int(s == "1");
        }
        r.curve = get("curve");
        return r;
    }
};

}  // namespace

ConvergenceLog readConvergenceLog(const std::string& path) {
    std::ifstream in(path);
    if (!in) throwError("cannot open the convergence log {}", path);
    ConvergenceLog log;
    log.path = path;
    std::string line;
    int lineNo = 0;
    std::map<std::string, int> col;  // column name -> field index
    bool sawMagic = false;
    auto fail = [&](const std::string& what) -> void {
        throwError("{}:{}: {}", path, lineNo, what);
    };
    while (std::getline(in, line)) {
        ++lineNo;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        if (line[0] == '#') {
            if (readMetaLine(line, log.meta)) sawMagic = true;
            continue;
        }
        const std::vector<std::string> f = splitFields(line);
        if (col.empty()) {
            if (!sawMagic)
                fail("not a tessera convergence log (no '# tessera convergence log' line)");
            for (size_t i = 0; i < f.size(); ++i) col[f[i]] = int(i);
            for (const char* need : {"pass", "seconds", "spp", "est_relmse", "relmse"})
                if (!col.count(need)) fail(fmt::format("header lacks the column '{}'", need));
            continue;
        }
        if (f.size() != col.size())
            fail(fmt::format("{} fields where the header has {}", f.size(), col.size()));
        const CsvRow row{f, col, path, lineNo};
        log.records.push_back(row.record());
        if (log.meta.integrator.empty()) log.meta.integrator = row.get("integrator");
        if (log.meta.label.empty() && row.get("curve") != log.meta.integrator)
            log.meta.label = row.get("curve");
    }
    if (col.empty()) throwError("{}: not a tessera convergence log (no CSV header)", path);
    return log;
}

double processCpuSeconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

std::vector<CurvePoint> curvePoints(const ConvergenceLog& log, bool* usedTrue) {
    bool allTrue = !log.records.empty();
    for (auto& r : log.records) allTrue &= hasValue(r.relMSE);
    if (usedTrue) *usedTrue = allTrue;
    std::vector<CurvePoint> pts;
    for (auto& r : log.records) {
        double e = allTrue ? r.relMSE : r.estRelMSE;
        if (hasValue(e) && e > 0 && r.seconds > 0)
            pts.push_back({r.seconds, e, allTrue || r.estReliable != 0});
    }
    std::sort(pts.begin(), pts.end(), [](auto& a, auto& b) { return a.seconds < b.seconds; });
    return pts;
}

std::optional<double> fitLogLogSlope(const std::vector<CurvePoint>& pts) {
    if (pts.size() < 2) return std::nullopt;
    double n = double(pts.size()), sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (auto& p : pts) {
        double x = std::log(p.seconds), y = std::log(p.error);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    double d = n * sxx - sx * sx;
    if (!(std::abs(d) > 1e-300)) return std::nullopt;
    return (n * sxy - sx * sy) / d;
}

namespace {
double lerpLog(double x0, double y0, double x1, double y1, double x) {
    double lx0 = std::log(x0), lx1 = std::log(x1);
    if (lx1 == lx0) return y0;
    double u = (std::log(x) - lx0) / (lx1 - lx0);
    return std::exp(std::log(y0) + u * (std::log(y1) - std::log(y0)));
}
}  // namespace

std::optional<double> errorAtTime(const std::vector<CurvePoint>& pts, double t) {
    if (pts.empty() || t < pts.front().seconds || t > pts.back().seconds) return std::nullopt;
    for (size_t i = 0; i + 1 < pts.size(); ++i)
        if (t <= pts[i + 1].seconds)
            return lerpLog(pts[i].seconds, pts[i].error, pts[i + 1].seconds, pts[i + 1].error, t);
    return pts.back().error;
}

std::optional<double> timeToError(const std::vector<CurvePoint>& pts, double target) {
    if (pts.empty()) return std::nullopt;
    if (pts.front().error <= target) return pts.front().seconds;
    for (size_t i = 0; i + 1 < pts.size(); ++i)
        if (pts[i + 1].error <= target)
            // Swap roles: time as a function of error, linear in log-log on this segment.
            return lerpLog(pts[i].error, pts[i].seconds, pts[i + 1].error, pts[i + 1].seconds,
                           target);
    return std::nullopt;
}

}  // namespace tessera

#include "tessera/image.h"

namespace tessera {

std::string referenceHalfPath(const std::string& reference, int half) {
    std::filesystem::path p(reference);
    return (p.parent_path() / (p.stem().string() + ".half" + std::to_string(half) + ".exr"))
        .string();
}

double referenceSelfRelMSE(const std::string& reference) {
    std::string p0 = referenceHalfPath(reference, 0), p1 = referenceHalfPath(reference, 1);
    if (!std::filesystem::exists(p0) || !std::filesystem::exists(p1)) return kNoValue;
    Metadata m0, m1;
    Image h0 = readExr(p0, &m0), h1 = readExr(p1, &m1);
    double n0 = m0.count("tessera.spp") ? std::atof(m0["tessera.spp"].c_str()) : 1;
    double n1 = m1.count("tessera.spp") ? std::atof(m1["tessera.spp"].c_str()) : 1;
    if (!(n0 > 0 && n1 > 0)) n0 = n1 = 1;
    return compareImages(h0, h1).relmse * n0 * n1 / ((n0 + n1) * (n0 + n1));
}

}  // namespace tessera
