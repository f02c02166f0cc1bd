// The plot's layout and its drawing calls (plot_draw.h), shared by the SVG and PNG writers.
#include "plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "plot_draw.h"
#include "tessera/error.h"
#include "tessera/image.h"

namespace tessera::cli {

namespace plot {
namespace {

// Cell sizes (plot_draw.h) close to matplotlib's defaults at 100 dpi (10 pt text, 8 pt
// legend, 12 pt title).
constexpr double kTickCell = 1.4, kLabelCell = 1.4, kTitleCell = 1.7, kLegendCell = 1.15;
constexpr double kPad = 10, kTickLength = 5, kMinorTickLength = 3;
constexpr double kCurveWidth = 1.9, kMarkerRadius = 2.2, kGuideWidth = 1.5;
// matplotlib's "tab10" colours, in its order.
constexpr uint32_t kPalette[] = {0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd,
                                 0x8c564b, 0xe377c2, 0x7f7f7f, 0xbcbd22, 0x17becf};
constexpr Color kBlack{0x000000}, kGuide{0x808080}, kGrid{0xb0b0b0, 0.25}, kNone{0, 0};

// A log10 range.
struct Axis {
    double lo = 0, hi = 1;
};

// The range of values from `lo` to `hi` with matplotlib's 5% margins, at least half a decade
// wide so that two ticks are labelled.
Axis axisOf(double lo, double hi) {
    Axis a{std::log10(lo), std::log10(hi)};
    constexpr double kMinSpan = 0.5;
    if (a.hi - a.lo < kMinSpan) {
        double c = 0.5 * (a.lo + a.hi);
        a = {c - kMinSpan / 2, c + kMinSpan / 2};
    }
    double m = 0.05 * (a.hi - a.lo);
    return {a.lo - m, a.hi + m};
}

struct Tick {
    double log10 = 0;  // position
    int mantissa = 1, exponent = 0;
    bool labelled = false;
};

// Ticks at k·10^d inside the range; decades are labelled, or when fewer than two are in range,
// 1, 2 and 5 times a decade (all nine if that is still fewer than two). More than eight
// labelled decades keep every n-th.
std::vector<Tick> ticksOf(Axis a) {
    std::vector<Tick> t;
    for (int d = int(std::floor(a.lo)); d <= int(std::ceil(a.hi)); ++d)
        for (int k = 1; k <= 9; ++k) {
            double l = d + std::log10(double(k));
            if (l >= a.lo - 1e-9 && l <= a.hi + 1e-9) t.push_back({l, k, d, false});
        }
    auto label = [&](auto pick) {
        int n = 0;
        for (Tick& k : t) n += (k.labelled = pick(k));
        return n;
    };
    int decades =
        int(std::count_if(t.begin(), t.end(), [](const Tick& k) { return k.mantissa == 1; }));
    if (decades >= 2) {
        int every = (decades + 7) / 8;
        label([&](const Tick& k) { return k.mantissa == 1 && k.exponent % every == 0; });
    } else if (label([](const Tick& k) {
                   return k.mantissa == 1 || k.mantissa == 2 || k.mantissa == 5;
               }) < 2) {
        label([](const Tick&) { return true; });
    }
    return t;
}

std::string mantissaText(const Tick& t) {
    return t.mantissa == 1 ? std::string() : fmt::format("{}\u00d7", t.mantissa);
}

struct Frame {
    double left = 0, top = 0, right = 0, bottom = 0;
    Axis x, y;
    std::vector<Tick> xTicks, yTicks;
    double px(double l) const { return left + (l - x.lo) / (x.hi - x.lo) * (right - left); }
    double py(double l) const { return bottom - (l - y.lo) / (y.hi - y.lo) * (bottom - top); }
    Pt at(double seconds, double error) const {
        return {px(std::log10(seconds)), py(std::log10(error))};
    }
};

struct Entry {
    std::string label;
    Color color;
    Dash dash;
    bool marker;
    std::vector<Pt> pts;
    bool hollow = false;  // a legend entry for the hollow markers alone (no line)
};

// A marker of the estimate: filled where it is reliable, a ring where it is not.
void drawMarker(Painter& p, Pt at, Color c, bool reliable) {
    p.marker(at, reliable ? kMarkerRadius : kMarkerRadius + 0.8, c);
    if (!reliable) p.marker(at, kMarkerRadius - 0.2, Color{0xffffff});
}

// The guide of slope −1 through the geometric mean of the curves' first points, over the
// time the curves span (as the Python plot drew it); empty when they span no time.
std::vector<CurvePoint> guideOf(const std::vector<const PlotCurve*>& curves) {
    double lt = 0, le = 0, tmin = INFINITY, tmax = 0;
    for (const PlotCurve* c : curves) {
        lt += std::log(c->points.front().seconds);
        le += std::log(c->points.front().error);
        tmin = std::min(tmin, c->points.front().seconds);
        tmax = std::max(tmax, c->points.back().seconds);
    }
    if (!(tmax > tmin)) return {};
    double t0 = std::exp(lt / double(curves.size())), e0 = std::exp(le / double(curves.size()));
    return {{tmin, e0 * t0 / tmin}, {tmax, e0 * t0 / tmax}};
}

// The frame around the data: ranges, ticks, then margins that fit the tick labels.
Frame frameOf(const std::vector<const PlotCurve*>& curves, const std::vector<CurvePoint>& guide) {
    double t0 = INFINITY, t1 = 0, e0 = INFINITY, e1 = 0;
    auto take = [&](const CurvePoint& p) {
        t0 = std::min(t0, p.seconds), t1 = std::max(t1, p.seconds);
        e0 = std::min(e0, p.error), e1 = std::max(e1, p.error);
    };
    for (const PlotCurve* c : curves) {
        for (const CurvePoint& p : c->points) take(p);
        if (hasValue(c->trainingSeconds) && c->trainingSeconds > 0)
            take({c->trainingSeconds, c->points.front().error});
    }
    for (const CurvePoint& p : guide) take(p);
    Frame f;
    f.x = axisOf(t0, t1);
    f.y = axisOf(e0, e1);
    f.xTicks = ticksOf(f.x);
    f.yTicks = ticksOf(f.y);
    double labelW = 0;
    for (const Tick& t : f.yTicks)
        if (t.labelled)
            labelW = std::max(labelW, powerWidth(mantissaText(t), t.exponent, kTickCell));
    // Pixel centres, so that the frame's 1-pixel lines are crisp in the PNG.
    auto snap = [](double v) { return std::floor(v) + 0.5; };
    f.left = snap(kPad + kGlyphRows * kLabelCell + 8 + labelW + 4 + kTickLength);
    f.right = snap(kPlotWidth - 20);
    f.top = snap(kPad + kGlyphRows * kTitleCell + 10);
    const double xLabelBase = kPlotHeight - kPad - 2 * kLabelCell;
    const double tickBase = xLabelBase - kGlyphAscent * kLabelCell - 8;
    f.bottom = snap(tickBase - (kExponentRaise + kGlyphAscent * kExponentScale) * kTickCell - 4 -
                    kTickLength);
    return f;
}

void drawGridAndTicks(const Frame& f, Painter& p) {
    for (const Tick& t : f.xTicks)
        p.line({{f.px(t.log10), f.top}, {f.px(t.log10), f.bottom}}, kGrid, 0.8, Dash::Solid);
    for (const Tick& t : f.yTicks)
        p.line({{f.left, f.py(t.log10)}, {f.right, f.py(t.log10)}}, kGrid, 0.8, Dash::Solid);
    for (const Tick& t : f.xTicks) {
        double x = f.px(t.log10), len = t.mantissa == 1 ? kTickLength : kMinorTickLength;
        p.line({{x, f.bottom}, {x, f.bottom + len}}, kBlack, t.mantissa == 1 ? 1 : 0.8,
               Dash::Solid);
        if (t.labelled)
            p.power({x, f.bottom + kTickLength + 4 +
                            (kExponentRaise + kGlyphAscent * kExponentScale) * kTickCell},
                    mantissaText(t), t.exponent, kTickCell, Anchor::Middle, kBlack);
    }
    for (const Tick& t : f.yTicks) {
        double y = f.py(t.log10), len = t.mantissa == 1 ? kTickLength : kMinorTickLength;
        p.line({{f.left - len, y}, {f.left, y}}, kBlack, t.mantissa == 1 ? 1 : 0.8, Dash::Solid);
        if (t.labelled)
            p.power({f.left - kTickLength - 4, y + 0.5 * kGlyphAscent * kTickCell}, mantissaText(t),
                    t.exponent, kTickCell, Anchor::End, kBlack);
    }
}

void drawLabels(const PlotSpec& s, const Frame& f, Painter& p) {
    p.rect(f.left, f.top, f.right - f.left, f.bottom - f.top, kNone, kBlack, 1);
    const double cx = 0.5 * (f.left + f.right), cy = 0.5 * (f.top + f.bottom);
    p.text({cx, kPad + kGlyphAscent * kTitleCell}, s.title, kTitleCell, Anchor::Middle, kBlack);
    p.text({cx, kPlotHeight - kPad - 2 * kLabelCell}, s.xLabel, kLabelCell, Anchor::Middle, kBlack);
    p.text({kPad + kGlyphAscent * kLabelCell, cy}, s.yLabel, kLabelCell, Anchor::Middle, kBlack,
           true);
}

// The legend box in the corner of the frame (upper right, upper left, lower left, lower
// right, in matplotlib's order of preference) that covers the fewest points of the lines.
void drawLegend(const Frame& f, const std::vector<Entry>& entries, Painter& p) {
    constexpr double kInset = 8, kBoxPad = 6, kHandle = 22, kRow = 10 * kLegendCell + 4;
    double textW = 0;
    for (const Entry& e : entries) textW = std::max(textW, textWidth(e.label, kLegendCell));
    const double w = kBoxPad + kHandle + 6 + textW + kBoxPad;
    const double h = 2 * kBoxPad + kRow * double(entries.size()) - 4;
    const Pt corners[] = {{f.right - kInset - w, f.top + kInset},
                          {f.left + kInset, f.top + kInset},
                          {f.left + kInset, f.bottom - kInset - h},
                          {f.right - kInset - w, f.bottom - kInset - h}};
    Pt best = corners[0];
    size_t fewest = SIZE_MAX;
    for (const Pt& c : corners) {
        size_t n = 0;
        for (const Entry& e : entries)
            for (size_t i = 0; i + 1 < e.pts.size(); ++i)
                // Along each segment every 2 pixels or so, ends included.
                for (int k = 0, steps = 1 + int(std::hypot(e.pts[i + 1].x - e.pts[i].x,
                                                           e.pts[i + 1].y - e.pts[i].y) /
                                                2);
                     k <= steps; ++k) {
                    double u = double(k) / steps;
                    double x = e.pts[i].x + u * (e.pts[i + 1].x - e.pts[i].x);
                    double y = e.pts[i].y + u * (e.pts[i + 1].y - e.pts[i].y);
                    n += x >= c.x && x <= c.x + w && y >= c.y && y <= c.y + h;
                }
        if (n < fewest) fewest = n, best = c;
    }
    p.beginGroup("legend");
    p.rect(best.x, best.y, w, h, Color{0xffffff, 0.8}, Color{0xcccccc}, 1);
    for (size_t i = 0; i < entries.size(); ++i) {
        const Entry& e = entries[i];
        const double y = best.y + kBoxPad + kRow * double(i) + 0.5 * kGlyphAscent * kLegendCell;
        const double x0 = best.x + kBoxPad;
        if (!e.hollow)
            p.line({{x0, y}, {x0 + kHandle, y}}, e.color, e.marker ? kCurveWidth : kGuideWidth,
                   e.dash);
        if (e.marker) drawMarker(p, {x0 + kHandle / 2, y}, e.color, !e.hollow);
        p.text({x0 + kHandle + 6, y + 0.5 * kGlyphAscent * kLegendCell}, e.label, kLegendCell,
               Anchor::Start, kBlack);
    }
    p.endGroup();
}

}  // namespace

void draw(const PlotSpec& spec, Painter& p) {
    std::vector<const PlotCurve*> curves;
    for (const PlotCurve& c : spec.curves)
        if (!c.points.empty()) curves.push_back(&c);
    p.rect(0, 0, kPlotWidth, kPlotHeight, Color{0xffffff}, kNone, 0);
    if (curves.empty()) return;
    const std::vector<CurvePoint> guide = guideOf(curves);
    const Frame f = frameOf(curves, guide);
    drawGridAndTicks(f, p);
    // The guide first, so that the curves' markers are drawn over it.
    Entry guideEntry{"slope \u22121", kGuide, Dash::Dotted, false, {}};
    for (const CurvePoint& q : guide) guideEntry.pts.push_back(f.at(q.seconds, q.error));
    if (!guide.empty())
        p.line(guideEntry.pts, guideEntry.color, kGuideWidth, guideEntry.dash, "guide");
    std::vector<Entry> entries;
    for (size_t i = 0; i < curves.size(); ++i) {
        Entry e{curves[i]->label,
                Color{kPalette[i % std::size(kPalette)]},
                curves[i]->estimated ? Dash::Dashed : Dash::Solid,
                true,
                {}};
        for (const CurvePoint& q : curves[i]->points) e.pts.push_back(f.at(q.seconds, q.error));
        p.line(e.pts, e.color, kCurveWidth, e.dash, "curve");
        for (size_t k = 0; k < e.pts.size(); ++k)
            drawMarker(p, e.pts[k], e.color, curves[i]->points[k].reliable);
        if (double t = curves[i]->trainingSeconds; hasValue(t) && t > 0) {
            const double x = f.px(std::log10(t));
            p.line({{x, f.top}, {x, f.bottom}}, e.color, kGuideWidth, Dash::Dotted, "training");
        }
        entries.push_back(std::move(e));
    }
    if (!guide.empty()) entries.push_back(std::move(guideEntry));
    auto anyOf = [&](auto pred) {
        return std::any_of(curves.begin(), curves.end(), [&](const PlotCurve* c) {
            return std::any_of(c->points.begin(), c->points.end(), pred);
        });
    };
    if (anyOf([](const CurvePoint& q) { return !q.reliable; }))
        entries.push_back({"estimate not reliable", kGuide, Dash::Solid, true, {}, true});
    if (std::any_of(curves.begin(), curves.end(), [](const PlotCurve* c) {
            return hasValue(c->trainingSeconds) && c->trainingSeconds > 0;
        }))
        entries.push_back({"end of training", kGuide, Dash::Dotted, false, {}});
    drawLabels(spec, f, p);
    drawLegend(f, entries, p);
}

}  // namespace plot

PlotCurve plotCurve(const std::string& name, std::vector<CurvePoint> points, bool trueError) {
    PlotCurve c;
    c.label = trueError ? name : name + " (estimated)";
    c.points = std::move(points);
    c.estimated = !trueError;
    return c;
}

bool plotHasPoints(const PlotSpec& spec) {
    return std::any_of(spec.curves.begin(), spec.curves.end(),
                       [](const PlotCurve& c) { return !c.points.empty(); });
}

std::string plotSvg(const PlotSpec& spec) { return plot::renderSvg(spec); }

std::vector<float> plotRaster(const PlotSpec& spec) { return plot::renderRaster(spec); }

void writePlot(const PlotSpec& spec, const std::string& svgPath, const std::string& pngPath) {
    if (!svgPath.empty()) {
        std::ofstream o(svgPath, std::ios::binary);
        o << plotSvg(spec);
        if (!o.flush()) throwError("cannot write {}", svgPath);
    }
    if (!pngPath.empty()) {
        // writePng encodes linear values to sRGB: hand it the inverse of that encoding.
        std::vector<float> srgb = plotRaster(spec);
        Image img(kPlotWidth, kPlotHeight);
        for (size_t i = 0; i < srgb.size(); ++i) {
            double v = srgb[i];
            img.rgb[i] = float(v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4));
        }
        writePng(pngPath, img);
    }
}

std::string writeLogPlot(const std::string& logPath) {
    const ConvergenceLog log = readConvergenceLog(logPath);
    // One curve per `curve` value, as `tessera report` reads a log.
    std::map<std::string, ConvergenceLog> byCurve;
    std::vector<std::string> order;
    for (const ConvergenceRecord& r : log.records) {
        std::string key = r.curve.empty() ? log.meta.curveName() : r.curve;
        if (!byCurve.count(key)) order.push_back(key);
        byCurve[key].records.push_back(r);
    }
    PlotSpec spec;
    for (const std::string& key : order) {
        bool trueError = false;
        std::vector<CurvePoint> pts = curvePoints(byCurve[key], &trueError);
        std::string name = key.empty() ? std::filesystem::path(logPath).stem().string() : key;
        spec.curves.push_back(plotCurve(name, std::move(pts), trueError));
        spec.curves.back().trainingSeconds = log.meta.trainingSeconds;
    }
    if (!plotHasPoints(spec)) return "";
    std::filesystem::path base(logPath);
    const std::string png = std::filesystem::path(base).replace_extension(".png").string();
    writePlot(spec, std::filesystem::path(base).replace_extension(".svg").string(), png);
    return png;
}

}  // namespace tessera::cli
