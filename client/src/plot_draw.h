// What the plot's two writers share (plot.h): the drawing calls of one layout, made once for
// SVG and once for the raster, and the metrics of the built-in font that both lay text out
// with, so that the two images agree.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "plot.h"

namespace tessera::cli::plot {

struct Pt {
    double x = 0, y = 0;
};

struct Color {
    uint32_t rgb = 0;  // sRGB, 0xRRGGBB
    double alpha = 1;
};

enum class Dash { Solid, Dashed, Dotted };
enum class Anchor { Start, Middle, End };

// Text sizes are the side of one cell of the 5x9 glyphs (7 cells above the baseline, 2 below),
// in pixels; a character advances 6 cells.
inline constexpr int kGlyphColumns = 5, kGlyphRows = 9, kGlyphAscent = 7, kGlyphAdvance = 6;

// Code points of UTF-8 text (bad bytes become '?').
std::vector<uint32_t> codePoints(const std::string& utf8);
// The 5 bits of each of the 9 rows of a glyph (bit 4 is the leftmost column); a character the
// font lacks is drawn as '?'.
const uint8_t* glyphRows(uint32_t codePoint);
// Width of a text at a cell size, from the first glyph's left to the last one's right.
double textWidth(const std::string& utf8, double cell);
// "10" with a raised exponent, after an optional mantissa ("2×"): its width.
double powerWidth(const std::string& mantissa, int exponent, double cell);
// The exponent as it is drawn, with a true minus sign.
std::string exponentText(int exponent);
inline constexpr double kExponentScale = 0.7, kExponentRaise = 4;  // raise in cells of the base

class Painter {
public:
    virtual ~Painter() = default;
    // A polyline; `cls` names it in the SVG (the tests find curves by it).
    virtual void line(const std::vector<Pt>& pts, Color c, double width, Dash dash,
                      const std::string& cls = "") = 0;
    virtual void marker(Pt p, double radius, Color c) = 0;
    // A rectangle, filled (fill.alpha > 0) and stroked (stroke.alpha > 0).
    virtual void rect(double x, double y, double w, double h, Color fill, Color stroke,
                      double strokeWidth) = 0;
    // Text whose baseline starts, centres or ends at `p`; `vertical` reads upwards.
    virtual void text(Pt p, const std::string& utf8, double cell, Anchor anchor, Color c,
                      bool vertical = false) = 0;
    // "2×10⁻³" (mantissa "2×", exponent -3), or "10⁻³" with an empty mantissa.
    virtual void power(Pt p, const std::string& mantissa, int exponent, double cell, Anchor anchor,
                       Color c) = 0;
    // Groups in the SVG (the legend); nothing in the raster.
    virtual void beginGroup(const std::string& /*cls*/) {}
    virtual void endGroup() {}
};

// Makes every drawing call of the plot of `spec` on `p`.
void draw(const PlotSpec& spec, Painter& p);
// The two writers (plot_svg.cpp, plot_raster.cpp).
std::string renderSvg(const PlotSpec& spec);
std::vector<float> renderRaster(const PlotSpec& spec);

}  // namespace tessera::cli::plot
