// The plot rasterized: the drawing calls of plot.cpp as anti-aliased coverage (exact area for
// rectangles and glyph cells, distance to the centre line for lines and discs) blended in
// sRGB, as browsers draw the SVG; text in a built-in 5x9 bitmap font.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include "plot_draw.h"

namespace tessera::cli::plot {

namespace {

// ASCII 32 to 126, one string a glyph: rows from the top separated by '|', '#' drawn, five
// columns; rows 0-6 stand on the baseline, 7-8 hang below it; rows not given are empty.
constexpr const char* kAscii[95] = {
    "",                                                       // space
    "..#..|..#..|..#..|..#..|..#..|.....|..#..",              // !
    ".#.#.|.#.#.|.#.#.",                                      // "
    ".#.#.|.#.#.|#####|.#.#.|#####|.#.#.|.#.#.",              // #
    "..#..|.####|#.#..|.###.|..#.#|####.|..#..",              // $
    "##...|##..#|...#.|..#..|.#...|#..##|...##",              // %
    ".##..|#..#.|#.#..|.#...|#.#.#|#..#.|.##.#",              // &
    "..#..|..#..|.#...",                                      // '
    "...#.|..#..|.#...|.#...|.#...|..#..|...#.",              // (
    ".#...|..#..|...#.|...#.|...#.|..#..|.#...",              // )
    ".....|..#..|#.#.#|.###.|#.#.#|..#..",                    // *
    ".....|..#..|..#..|#####|..#..|..#..",                    // +
    ".....|.....|.....|.....|.....|..##.|...#.|..#..",        // ,
    ".....|.....|.....|.###.",                                // -
    ".....|.....|.....|.....|.....|.##..|.##..",              // .
    ".....|....#|...#.|..#..|.#...|#....",                    // /
    ".###.|#...#|#..##|#.#.#|##..#|#...#|.###.",              // 0
    "..#..|.##..|..#..|..#..|..#..|..#..|.###.",              // 1
    ".###.|#...#|....#|...#.|..#..|.#...|#####",              // 2
    "#####|...#.|..#..|...#.|....#|#...#|.###.",              // 3
    "...#.|..##.|.#.#.|#..#.|#####|...#.|...#.",              // 4
    "#####|#....|####.|....#|....#|#...#|.###.",              // 5
    "..##.|.#...|#....|####.|#...#|#...#|.###.",              // 6
    "#####|....#|...#.|..#..|.#...|.#...|.#...",              // 7
    ".###.|#...#|#...#|.###.|#...#|#...#|.###.",              // 8
    ".###.|#...#|#...#|.####|....#|...#.|.##..",              // 9
    ".....|.##..|.##..|.....|.##..|.##..",                    // :
    ".....|.##..|.##..|.....|.##..|.##..|..#..|.#...",        // ;
    "...#.|..#..|.#...|#....|.#...|..#..|...#.",              // <
    ".....|.....|#####|.....|#####",                          // =
    ".#...|..#..|...#.|....#|...#.|..#..|.#...",              // >
    ".###.|#...#|....#|...#.|..#..|.....|..#..",              // ?
    ".###.|#...#|....#|.##.#|#.#.#|#.#.#|.###.",              // @
    ".###.|#...#|#...#|#####|#...#|#...#|#...#",              // A
    "####.|#...#|#...#|####.|#...#|#...#|####.",              // B
    ".###.|#...#|#....|#....|#....|#...#|.###.",              // C
    "###..|#..#.|#...#|#...#|#...#|#..#.|###..",              // D
    "#####|#....|#....|####.|#....|#....|#####",              // E
    "#####|#....|#....|####.|#....|#....|#....",              // F
    ".###.|#...#|#....|#.###|#...#|#...#|.####",              // G
    "#...#|#...#|#...#|#####|#...#|#...#|#...#",              // H
    ".###.|..#..|..#..|..#..|..#..|..#..|.###.",              // I
    "..###|...#.|...#.|...#.|...#.|#..#.|.##..",              // J
    "#...#|#..#.|#.#..|##...|#.#..|#..#.|#...#",              // K
    "#....|#....|#....|#....|#....|#....|#####",              // L
    "#...#|##.##|#.#.#|#.#.#|#...#|#...#|#...#",              // M
    "#...#|#...#|##..#|#.#.#|#..##|#...#|#...#",              // N
    ".###.|#...#|#...#|#...#|#...#|#...#|.###.",              // O
    "####.|#...#|#...#|####.|#....|#....|#....",              // P
    ".###.|#...#|#...#|#...#|#.#.#|#..#.|.##.#",              // Q
    "####.|#...#|#...#|####.|#.#..|#..#.|#...#",              // R
    ".####|#....|#....|.###.|....#|....#|####.",              // S
    "#####|..#..|..#..|..#..|..#..|..#..|..#..",              // T
    "#...#|#...#|#...#|#...#|#...#|#...#|.###.",              // U
    "#...#|#...#|#...#|#...#|#...#|.#.#.|..#..",              // V
    "#...#|#...#|#...#|#.#.#|#.#.#|#.#.#|.#.#.",              // W
    "#...#|#...#|.#.#.|..#..|.#.#.|#...#|#...#",              // X
    "#...#|#...#|.#.#.|..#..|..#..|..#..|..#..",              // Y
    "#####|....#|...#.|..#..|.#...|#....|#####",              // Z
    ".###.|.#...|.#...|.#...|.#...|.#...|.###.",              // [
    ".....|#....|.#...|..#..|...#.|....#",                    // backslash
    ".###.|...#.|...#.|...#.|...#.|...#.|.###.",              // ]
    "..#..|.#.#.|#...#",                                      // ^
    ".....|.....|.....|.....|.....|.....|.....|#####",        // _
    ".#...|..#..|...#.",                                      // `
    ".....|.....|.###.|....#|.####|#...#|.####",              // a
    "#....|#....|#.##.|##..#|#...#|#...#|####.",              // b
    ".....|.....|.###.|#....|#....|#...#|.###.",              // c
    "....#|....#|.##.#|#..##|#...#|#...#|.####",              // d
    ".....|.....|.###.|#...#|#####|#....|.###.",              // e
    "..##.|.#..#|.#...|###..|.#...|.#...|.#...",              // f
    ".....|.....|.####|#...#|#...#|#...#|.####|....#|.###.",  // g
    "#....|#....|#.##.|##..#|#...#|#...#|#...#",              // h
    "..#..|.....|.##..|..#..|..#..|..#..|.###.",              // i
    "...#.|.....|..##.|...#.|...#.|...#.|...#.|#..#.|.##..",  // j
    "#....|#....|#..#.|#.#..|##...|#.#..|#..#.",              // k
    ".##..|..#..|..#..|..#..|..#..|..#..|.###.",              // l
    ".....|.....|##.#.|#.#.#|#.#.#|#...#|#...#",              // m
    ".....|.....|#.##.|##..#|#...#|#...#|#...#",              // n
    ".....|.....|.###.|#...#|#...#|#...#|.###.",              // o
    ".....|.....|####.|#...#|#...#|#...#|####.|#....|#....",  // p
    ".....|.....|.####|#...#|#...#|#...#|.####|....#|....#",  // q
    ".....|.....|#.##.|##..#|#....|#....|#....",              // r
    ".....|.....|.####|#....|.###.|....#|####.",              // s
    ".#...|.#...|###..|.#...|.#...|.#..#|..##.",              // t
    ".....|.....|#...#|#...#|#...#|#..##|.##.#",              // u
    ".....|.....|#...#|#...#|#...#|.#.#.|..#..",              // v
    ".....|.....|#...#|#...#|#.#.#|#.#.#|.#.#.",              // w
    ".....|.....|#...#|.#.#.|..#..|.#.#.|#...#",              // x
    ".....|.....|#...#|#...#|#...#|#...#|.####|....#|.###.",  // y
    ".....|.....|#####|...#.|..#..|.#...|#####",              // z
    "...#.|..#..|..#..|.#...|..#..|..#..|...#.",              // {
    "..#..|..#..|..#..|..#..|..#..|..#..|..#..|..#..",        // |
    ".#...|..#..|..#..|...#.|..#..|..#..|.#...",              // }
    ".....|.....|.#...|#.#.#|...#.",                          // ~
};
// The few others the plot writes: the minus sign, the multiplication sign, the middle dot.
constexpr const char* kMinus = ".....|.....|.....|#####";
constexpr const char* kTimes = ".....|#...#|.#.#.|..#..|.#.#.|#...#";
constexpr const char* kMiddleDot = ".....|.....|.....|..#..";

using Glyph = std::array<uint8_t, kGlyphRows>;

Glyph parse(const char* s) {
    Glyph g{};
    for (size_t row = 0, col = 0; *s && row < g.size(); ++s) {
        if (*s == '|') {
            ++row, col = 0;
            continue;
        }
        if (*s == '#' && col < size_t(kGlyphColumns)) g[row] |= uint8_t(1u << (4 - col));
        ++col;
    }
    return g;
}

}  // namespace

std::vector<uint32_t> codePoints(const std::string& utf8) {
    std::vector<uint32_t> out;
    for (size_t i = 0; i < utf8.size();) {
        const auto b = static_cast<unsigned char>(utf8[i]);
        const int n = b < 0x80         ? 1
                      : (b >> 5) == 6  ? 2
                      : (b >> 4) == 14 ? 3
                      : (b >> 3) == 30 ? 4
                                       : 0;
        uint32_t cp = n == 1 ? b : n == 2 ? (b & 0x1f) : n == 3 ? (b & 0x0f) : (b & 0x07);
        bool ok = n > 0 && i + size_t(n) <= utf8.size();
        for (int k = 1; ok && k < n; ++k) {
            const auto c = static_cast<unsigned char>(utf8[i + size_t(k)]);
            ok = (c >> 6) == 2;
            cp = (cp << 6) | (c & 0x3f);
        }
        out.push_back(ok ? cp : uint32_t('?'));
        i += ok ? size_t(n) : 1;
    }
    return out;
}

const uint8_t* glyphRows(uint32_t cp) {
    static const auto table = [] {
        std::array<Glyph, 95 + 3> t{};
        for (size_t i = 0; i < 95; ++i) t[i] = parse(kAscii[i]);
        t[95] = parse(kMinus);
        t[96] = parse(kTimes);
        t[97] = parse(kMiddleDot);
        return t;
    }();
    if (cp >= 32 && cp < 127) return table[cp - 32].data();
    if (cp == 0x2212 || cp == 0x2013) return table[95].data();
    if (cp == 0xd7) return table[96].data();
    if (cp == 0xb7) return table[97].data();
    return table['?' - 32].data();
}

double textWidth(const std::string& utf8, double cell) {
    const size_t n = codePoints(utf8).size();
    return n ? (double(n) * kGlyphAdvance - 1) * cell : 0;
}

std::string exponentText(int exponent) {
    return exponent < 0 ? "\u2212" + std::to_string(-exponent) : std::to_string(exponent);
}

double powerWidth(const std::string& mantissa, int exponent, double cell) {
    return double(codePoints(mantissa + "10").size()) * kGlyphAdvance * cell +
           textWidth(exponentText(exponent), cell * kExponentScale);
}

namespace {

double clamp01(double v) { return v < 0 ? 0 : v > 1 ? 1 : v; }

class RasterPainter : public Painter {
public:
    std::vector<float> rgb = std::vector<float>(size_t(kPlotWidth) * kPlotHeight * 3, 1.0f);

    void line(const std::vector<Pt>& pts, Color c, double width, Dash dash,
              const std::string&) override {
        if (dash == Dash::Solid) {
            for (size_t i = 0; i + 1 < pts.size(); ++i) segment(pts[i], pts[i + 1], width, true);
            if (pts.size() == 1) segment(pts[0], pts[0], width, true);
        } else {
            dashed(pts, width, dash == Dash::Dashed ? 3.7 * width : width,
                   dash == Dash::Dashed ? 1.6 * width : 1.65 * width);
        }
        flush(c);
    }
    void marker(Pt p, double radius, Color c) override {
        forBox(p.x - radius - 1, p.y - radius - 1, p.x + radius + 1, p.y + radius + 1,
               [&](int x, int y) {
                   cover(x, y, clamp01(radius + 0.5 - std::hypot(x + 0.5 - p.x, y + 0.5 - p.y)));
               });
        flush(c);
    }
    void rect(double x, double y, double w, double h, Color fill, Color stroke,
              double sw) override {
        if (fill.alpha > 0) {
            area(x, y, x + w, y + h);
            flush(fill);
        }
        if (stroke.alpha > 0) {
            const double s = sw / 2;
            area(x - s, y - s, x + w + s, y + s, false);
            area(x - s, y + h - s, x + w + s, y + h + s, false);
            area(x - s, y - s, x + s, y + h + s, false);
            area(x + w - s, y - s, x + w + s, y + h + s, false);
            flush(stroke);
        }
    }
    void text(Pt p, const std::string& utf8, double cell, Anchor anchor, Color c,
              bool vertical) override {
        const double w = textWidth(utf8, cell);
        glyphs(p, utf8, cell,
               anchor == Anchor::Start    ? 0
               : anchor == Anchor::Middle ? -w / 2
                                          : -w,
               vertical);
        flush(c);
    }
    void power(Pt p, const std::string& mantissa, int exponent, double cell, Anchor anchor,
               Color c) override {
        const double w = powerWidth(mantissa, exponent, cell);
        double u = anchor == Anchor::Start ? 0 : anchor == Anchor::Middle ? -w / 2 : -w;
        const std::string base = mantissa + "10";
        glyphs(p, base, cell, u, false);
        u += double(codePoints(base).size()) * kGlyphAdvance * cell;
        glyphs({p.x, p.y - kExponentRaise * cell}, exponentText(exponent), cell * kExponentScale, u,
               false);
        flush(c);
    }

private:
    std::vector<float> cov_ = std::vector<float>(size_t(kPlotWidth) * kPlotHeight, 0.0f);
    std::vector<size_t> touched_;

    // Coverage of the shape being drawn: added (areas that do not overlap) or the largest.
    void cover(int x, int y, double c, bool add = false) {
        if (x < 0 || y < 0 || x >= kPlotWidth || y >= kPlotHeight || c <= 0) return;
        const size_t i = size_t(y) * kPlotWidth + size_t(x);
        if (cov_[i] == 0) touched_.push_back(i);
        cov_[i] = float(add ? std::min(1.0, cov_[i] + c) : std::max(double(cov_[i]), c));
    }
    // Blends the shape once, so that where its parts overlap it is not darker.
    void flush(Color c) {
        const float col[3] = {float((c.rgb >> 16) & 0xff) / 255, float((c.rgb >> 8) & 0xff) / 255,
                              float(c.rgb & 0xff) / 255};
        for (size_t i : touched_) {
            const float a = cov_[i] * float(c.alpha);
            for (int k = 0; k < 3; ++k) rgb[i * 3 + k] += (col[k] - rgb[i * 3 + k]) * a;
            cov_[i] = 0;
        }
        touched_.clear();
    }
    template <class F>
    void forBox(double x0, double y0, double x1, double y1, F&& f) {
        for (int y = std::max(0, int(std::floor(y0))); y <= std::min(kPlotHeight - 1, int(y1)); ++y)
            for (int x = std::max(0, int(std::floor(x0))); x <= std::min(kPlotWidth - 1, int(x1));
                 ++x)
                f(x, y);
    }
    // The exact area of [x0, x1] x [y0, y1] in each pixel.
    void area(double x0, double y0, double x1, double y1, bool add = true) {
        forBox(x0, y0, x1, y1, [&](int x, int y) {
            const double ox = std::min(x1, x + 1.0) - std::max(x0, double(x));
            const double oy = std::min(y1, y + 1.0) - std::max(y0, double(y));
            if (ox > 0 && oy > 0) cover(x, y, ox * oy, add);
        });
    }
    // A segment `width` wide: with round ends (solid lines, whose joins are then round as
    // the SVG's), or cut square at its ends (the pieces of a dashed line, as the SVG's).
    void segment(Pt a, Pt b, double width, bool round) {
        const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy), r = width / 2;
        forBox(std::min(a.x, b.x) - r - 1, std::min(a.y, b.y) - r - 1, std::max(a.x, b.x) + r + 1,
               std::max(a.y, b.y) + r + 1, [&](int x, int y) {
                   const double px = x + 0.5 - a.x, py = y + 0.5 - a.y;
                   const double s = len > 0 ? (px * dx + py * dy) / len : 0;
                   if (round) {
                       const double t = std::clamp(s, 0.0, len);
                       const double d = len > 0 ? std::hypot(px - t * dx / len, py - t * dy / len)
                                                : std::hypot(px, py);
                       cover(x, y, clamp01(r + 0.5 - d));
                   } else {
                       const double d = std::abs(px * dy - py * dx) / len;
                       cover(x, y,
                             clamp01(r + 0.5 - d) * clamp01(s + 0.5) * clamp01(len - s + 0.5));
                   }
               });
    }
    // Pieces `on` long every `on + off` along the polyline, the pattern carried over its
    // corners.
    void dashed(const std::vector<Pt>& pts, double width, double on, double off) {
        double phase = 0;  // distance into the current on + off period
        for (size_t i = 0; i + 1 < pts.size(); ++i) {
            const Pt a = pts[i], b = pts[i + 1];
            const double len = std::hypot(b.x - a.x, b.y - a.y);
            if (len <= 0) continue;
            auto at = [&](double s) {
                return Pt{a.x + (b.x - a.x) * s / len, a.y + (b.y - a.y) * s / len};
            };
            for (double s = 0; s < len;) {
                const bool drawn = phase < on;
                const double step = std::min(len - s, (drawn ? on : on + off) - phase);
                if (drawn) segment(at(s), at(s + step), width, false);
                s += step;
                phase += step;
                if (phase >= on + off - 1e-9) phase = 0;
            }
        }
    }
    // Glyph cells as areas; `u` is where the text starts along its baseline from `p`.
    void glyphs(Pt p, const std::string& utf8, double cell, double u, bool vertical) {
        for (uint32_t cp : codePoints(utf8)) {
            const uint8_t* rows = glyphRows(cp);
            for (int row = 0; row < kGlyphRows; ++row)
                for (int col = 0; col < kGlyphColumns; ++col) {
                    if (!(rows[row] & (1u << (4 - col)))) continue;
                    const double u0 = u + col * cell, v0 = (row - kGlyphAscent) * cell;
                    if (vertical)
                        area(p.x + v0, p.y - u0 - cell, p.x + v0 + cell, p.y - u0);
                    else
                        area(p.x + u0, p.y + v0, p.x + u0 + cell, p.y + v0 + cell);
                }
            u += kGlyphAdvance * cell;
        }
    }
};

}  // namespace

std::vector<float> renderRaster(const PlotSpec& spec) {
    RasterPainter p;
    draw(spec, p);
    return std::move(p.rgb);
}

}  // namespace tessera::cli::plot
