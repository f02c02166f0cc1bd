// The error-against-time plot of convergence logs (`tessera report`, `submit --reference
// --wait`), drawn here without any plotting library: SVG written as text and PNG rasterized
// into an RGB buffer (with a built-in bitmap font) and encoded by writePng. Both have the
// same layout, pixel for pixel: log-log axes with tick labels and a grid, one curve per log
// (solid with the true relMSE, dashed with the live estimate; hollow markers where the estimate
// is not reliable; a dotted vertical line where a curve's training ended), a slope −1 guide
// through the
// geometric mean of the curves' first points, and a legend placed where it hides the fewest
// points.
#pragma once

#include <string>
#include <vector>

#include "tessera/convergence.h"

namespace tessera::cli {

struct PlotCurve {
    std::string label;
    std::vector<CurvePoint> points;  // positive seconds and error, in increasing time
    bool estimated = false;          // the live estimate rather than the true error: dashed
    // Seconds of training before the first point (path_guided): a dotted vertical line.
    double trainingSeconds = kNoValue;
};

struct PlotSpec {
    std::string title = "Error against run time";
    std::string xLabel = "wall-clock seconds", yLabel = "relMSE";
    std::vector<PlotCurve> curves;  // curves without points are left out
};

// The size of both images, in pixels.
inline constexpr int kPlotWidth = 640, kPlotHeight = 460;

// A curve as `tessera report` names it: the label, with " (estimated)" when the error is the
// live estimate (`trueError` false).
PlotCurve plotCurve(const std::string& name, std::vector<CurvePoint> points, bool trueError);
// True when some curve has a point to draw.
bool plotHasPoints(const PlotSpec& spec);

// The plot as an SVG document.
std::string plotSvg(const PlotSpec& spec);
// The plot rasterized: sRGB values in [0, 1], 3 per pixel, row-major, kPlotWidth x kPlotHeight.
std::vector<float> plotRaster(const PlotSpec& spec);
// Writes the SVG and the PNG (either path may be empty); throws tessera::Error when a file
// cannot be written.
void writePlot(const PlotSpec& spec, const std::string& svgPath, const std::string& pngPath);

// Draws the curves of the convergence log LOG.csv into LOG.svg and LOG.png beside it. Returns
// the PNG's path, or "" when no curve has an error value (a log needs two passes or a
// reference) and nothing was written.
std::string writeLogPlot(const std::string& logPath);

}  // namespace tessera::cli
