#pragma once
// A figure as data: one or more panels (x-y plots of lines and markers, or heatmaps) laid out on
// a grid. One drawing code (render.hpp) turns a Figure into PNG, SVG and PDF, so a figure looks
// the same in every format. Sizes are in typographic points (1/72 in).
//
// Colours follow the Okabe-Ito palette, which colour-blind readers can tell apart, and each
// series of a plot also has its own dash pattern (solid, dashed, dotted, dash-dot), so the
// figure still reads when printed in grey. Threading: plain values.

#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace anemone::reports {

struct Axis {
  std::string label;  // "time", "depth"
  std::string unit;   // "s", "m"; drawn as "depth [m]"
  bool log = false;   // base-10 logarithmic; non-positive values are left out
  // The range shown: at least [min, max] when given, always all the data (nothing is clipped),
  // widened to whole ticks.
  std::optional<double> min;
  std::optional<double> max;
};

enum class SeriesStyle { Line, Markers, LineMarkers };

// One data series. x and y have the same length; a NaN in either breaks the line (segments of a
// dataset are drawn that way). colour and dash are indices into the palette and the dash
// patterns, -1 for the series' own position in the plot.
struct Series {
  std::string label;  // the legend entry; empty: not in the legend
  std::vector<double> x;
  std::vector<double> y;
  SeriesStyle style = SeriesStyle::Line;
  int colour = -1;
  int dash = -1;
};

// A horizontal line across the plot at y = value (a baseline's score, a confidence band), drawn
// thin and dashed in grey, its label written small above its right end (not in the legend).
struct ReferenceLine {
  std::string label;
  double value = 0.0;
};

struct XYPlot {
  std::string title;
  Axis x;
  Axis y;
  std::vector<Series> series;
  std::vector<ReferenceLine> references;
};

// A grid of values: values[row][column], rows along the y axis (bottom to top), columns along x.
// Each cell is coloured on a viridis-like scale (dark = low) and carries its value as text; NaN
// cells are left white and marked "n/a".
struct Heatmap {
  std::string title;
  Axis x;  // label and unit only
  Axis y;
  std::vector<std::string> x_labels;
  std::vector<std::string> y_labels;
  std::vector<std::vector<double>> values;
  int digits = 1;  // decimals of the cell texts
  // The colour scale's range, widened to the values when they exceed it; unset: the panel's own
  // values. Panels of one figure given the same range compare by colour.
  std::optional<double> scale_min;
  std::optional<double> scale_max;
};

using Panel = std::variant<XYPlot, Heatmap>;

struct Figure {
  std::string id;       // file name stem (slugged by the writers)
  std::string caption;  // written below the figure
  std::vector<Panel> panels;
  int columns = 1;          // panels per row, filled row by row
  double width_pt = 468.0;  // the text width of a one-column A4 or letter page
  double panel_height_pt = 170.0;
  // Total height: rows of panels, each panel_height_pt high.
  double height_pt() const;
};

// The Okabe-Ito colours as "#rrggbb", in the order series use them.
const std::vector<std::string>& palette();

}  // namespace anemone::reports
