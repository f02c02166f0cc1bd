// The plot as SVG text: the drawing calls of plot.cpp written as elements, text in the
// viewer's sans-serif font sized to the built-in font's cells so that the layout holds.
#include <fmt/format.h>

#include "plot_draw.h"

namespace tessera::cli::plot {

namespace {

// A font size whose capitals are as tall as the glyphs' 7 cells (DejaVu Sans and Arial have
// capitals of about 0.73 em).
double fontSize(double cell) { return kGlyphAscent * cell / 0.73; }

std::string escaped(const std::string& s) {
    std::string o;
    for (char c : s) switch (c) {
            case '&': o += "&amp;"; break;
            case '<': o += "&lt;"; break;
            case '>': o += "&gt;"; break;
            case '"': o += "&quot;"; break;
            case '\'': o += "&apos;"; break;
            default:
                // XML 1.0 allows no control characters but tab, CR and LF.
                o += (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r')
                         ? ' '
                         : c;
        }
    return o;
}

std::string colorText(Color c) { return fmt::format("#{:06x}", c.rgb & 0xffffff); }

std::string paint(const char* what, Color c) {
    std::string s = fmt::format(" {}=\"{}\"", what, c.alpha > 0 ? colorText(c) : "none");
    if (c.alpha > 0 && c.alpha < 1) s += fmt::format(" {}-opacity=\"{:.3g}\"", what, c.alpha);
    return s;
}

const char* anchorText(Anchor a) {
    return a == Anchor::Start ? "start" : a == Anchor::Middle ? "middle" : "end";
}

class SvgPainter : public Painter {
public:
    std::string out;

    void line(const std::vector<Pt>& pts, Color c, double width, Dash dash,
              const std::string& cls) override {
        out += "<polyline";
        if (!cls.empty()) out += fmt::format(" class=\"{}\"", cls);
        out += " points=\"";
        for (size_t i = 0; i < pts.size(); ++i)
            out += fmt::format("{}{:.2f},{:.2f}", i ? " " : "", pts[i].x, pts[i].y);
        out += "\" fill=\"none\"" + paint("stroke", c) +
               fmt::format(" stroke-width=\"{:.3g}\" stroke-linejoin=\"round\"", width);
        if (dash == Dash::Dashed)
            out += fmt::format(" stroke-dasharray=\"{:.3g} {:.3g}\"", 3.7 * width, 1.6 * width);
        if (dash == Dash::Dotted)
            out += fmt::format(" stroke-dasharray=\"{:.3g} {:.3g}\"", 1 * width, 1.65 * width);
        out += "/>\n";
    }
    void marker(Pt p, double radius, Color c) override {
        out += fmt::format("<circle cx=\"{:.2f}\" cy=\"{:.2f}\" r=\"{:.3g}\"{}/>\n", p.x, p.y,
                           radius, paint("fill", c));
    }
    void rect(double x, double y, double w, double h, Color fill, Color stroke,
              double strokeWidth) override {
        out += fmt::format("<rect x=\"{:.2f}\" y=\"{:.2f}\" width=\"{:.2f}\" height=\"{:.2f}\"", x,
                           y, w, h) +
               paint("fill", fill) + paint("stroke", stroke);
        if (stroke.alpha > 0) out += fmt::format(" stroke-width=\"{:.3g}\"", strokeWidth);
        out += "/>\n";
    }
    void text(Pt p, const std::string& utf8, double cell, Anchor anchor, Color c,
              bool vertical) override {
        out +=
            fmt::format("<text x=\"{:.2f}\" y=\"{:.2f}\" font-size=\"{:.3g}\" text-anchor=\"{}\"",
                        p.x, p.y, fontSize(cell), anchorText(anchor)) +
            paint("fill", c);
        if (vertical) out += fmt::format(" transform=\"rotate(-90 {:.2f} {:.2f})\"", p.x, p.y);
        out += ">" + escaped(utf8) + "</text>\n";
    }
    void power(Pt p, const std::string& mantissa, int exponent, double cell, Anchor anchor,
               Color c) override {
        out +=
            fmt::format("<text x=\"{:.2f}\" y=\"{:.2f}\" font-size=\"{:.3g}\" text-anchor=\"{}\"",
                        p.x, p.y, fontSize(cell), anchorText(anchor)) +
            paint("fill", c) + ">" + escaped(mantissa) + "10" +
            fmt::format("<tspan dy=\"{:.2f}\" font-size=\"{:.3g}\">{}</tspan></text>\n",
                        -kExponentRaise * cell, fontSize(cell * kExponentScale),
                        escaped(exponentText(exponent)));
    }
    void beginGroup(const std::string& cls) override {
        out += fmt::format("<g class=\"{}\">\n", cls);
    }
    void endGroup() override { out += "</g>\n"; }
};

}  // namespace

std::string renderSvg(const PlotSpec& spec) {
    SvgPainter p;
    p.out = fmt::format(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" "
        "viewBox=\"0 0 {} {}\" font-family=\"DejaVu Sans, Arial, Helvetica, sans-serif\">\n"
        "<title>{}</title>\n",
        kPlotWidth, kPlotHeight, kPlotWidth, kPlotHeight, escaped(spec.title));
    draw(spec, p);
    p.out += "</svg>\n";
    return p.out;
}

}  // namespace tessera::cli::plot
