#include "draw.hpp"

#include <QColor>
#include <QFontMetricsF>
#include <QPainter>
#include <QPainterPath>
#include <QPen>
#include <QPolygonF>
#include <QString>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "anemone/schema/numbers.hpp"

namespace anemone::reports::detail {
namespace {

constexpr double kPad = 4.0;  // space around a panel's content
constexpr double kTickLength = 3.0;
constexpr double kLineWidth = 1.2;  // data lines
constexpr double kFrameWidth = 0.7;
constexpr int kTickFont = 8;
constexpr int kLabelFont = 9;
constexpr int kTitleFont = 9;

QString qs(const std::string& text) { return QString::fromStdString(text); }

std::string axis_title(const Axis& axis) {
  if (axis.unit.empty()) return axis.label;
  return axis.label + " [" + axis.unit + "]";
}

// The tick positions of one axis and the range they span (the data's range widened to whole
// ticks, so no data point lies outside the frame and nothing needs clipping).
struct Ticks {
  double lo = 0.0;
  double hi = 1.0;
  std::vector<double> values;
  std::vector<std::string> labels;
  bool log = false;
  double map(double v, double from, double to) const {  // v in data units to [from, to]
    const double t = log ? (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo))
                         : (v - lo) / (hi - lo);
    return from + t * (to - from);
  }
};

// Steps of 1, 2 or 5 times a power of ten, about `target` of them over [lo, hi].
Ticks linear_ticks(double lo, double hi, int target) {
  Ticks ticks;
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0.0, hi = 1.0;
  if (hi <= lo) {
    const double half = std::max(std::abs(lo) * 0.1, 0.5);
    lo -= half;
    hi += half;
  }
  const double raw = (hi - lo) / std::max(target, 1);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / magnitude;
  const double step = (f < 1.5 ? 1.0 : f < 3.0 ? 2.0 : f < 7.0 ? 5.0 : 10.0) * magnitude;
  const double first = std::floor(lo / step + 1e-9);
  const double last = std::ceil(hi / step - 1e-9);
  ticks.lo = first * step;
  ticks.hi = last * step;
  const int digits = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  // k takes whole values only (first and last are floor and ceil), which a double adds exactly.
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter)
  for (double k = first; k <= last + 0.5; k += 1.0) {
    double v = k * step;
    if (std::abs(v) < step * 1e-9) v = 0.0;  // never "-0.0"
    ticks.values.push_back(v);
    ticks.labels.push_back(format_fixed(v, digits));
  }
  return ticks;
}

// Decades (with 2 and 5 between them when the range spans less than two decades).
Ticks log_ticks(double lo, double hi) {
  Ticks ticks;
  ticks.log = true;
  if (!(lo > 0.0) || !std::isfinite(lo)) lo = 1.0;
  if (!(hi > lo) || !std::isfinite(hi)) hi = lo * 10.0;
  const int first = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  const int last = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  ticks.lo = std::pow(10.0, first);
  ticks.hi = std::pow(10.0, std::max(last, first + 1));
  const bool fine = last - first <= 2;
  for (int e = first; e <= std::max(last, first + 1); ++e) {
    for (double m : {1.0, 2.0, 5.0}) {
      if (m != 1.0 && (!fine || e == std::max(last, first + 1))) continue;
      const double v = m * std::pow(10.0, e);
      ticks.values.push_back(v);
      ticks.labels.push_back(format_fixed(v, std::max(0, -e)));
    }
  }
  return ticks;
}

Ticks axis_ticks(const Axis& axis, const std::vector<double>& data, int target) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (double v : data) {
    if (!std::isfinite(v) || (axis.log && v <= 0.0)) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  // A given range is widened to the data if needed: nothing is drawn outside the frame (Qt 6.4's
  // SVG generator has no clipping, so the range is what keeps lines inside).
  if (axis.min) lo = std::min(lo, *axis.min);
  if (axis.max) hi = std::max(hi, *axis.max);
  if (lo > hi) lo = hi = 0.0;  // no data at all
  return axis.log ? log_ticks(lo, hi) : linear_ticks(lo, hi, target);
}

QColor palette_colour(int index) {
  const auto& colours = palette();
  return QColor(qs(colours[static_cast<std::size_t>(index) % colours.size()]));
}

// Solid, dashed, dotted, dash-dot: a series stays distinct in grey print.
void apply_dash(QPen& pen, int index) {
  switch (index % 4) {
    case 0:
      pen.setStyle(Qt::SolidLine);
      break;
    case 1:
      pen.setDashPattern({5.0, 2.5});
      break;
    case 2:
      pen.setDashPattern({1.2, 2.0});
      break;
    default:
      pen.setDashPattern({5.0, 2.0, 1.2, 2.0});
      break;
  }
}

// Circle, square, triangle, diamond, cycled like the colours.
void draw_marker(QPainter& painter, QPointF at, int shape, double radius) {
  switch (shape % 4) {
    case 0:
      painter.drawEllipse(at, radius, radius);
      break;
    case 1:
      painter.drawRect(QRectF(at.x() - radius, at.y() - radius, 2 * radius, 2 * radius));
      break;
    case 2:
      painter.drawPolygon(QPolygonF({QPointF(at.x(), at.y() - radius * 1.2),
                                     QPointF(at.x() + radius * 1.1, at.y() + radius * 0.8),
                                     QPointF(at.x() - radius * 1.1, at.y() + radius * 0.8)}));
      break;
    default:
      painter.drawPolygon(
          QPolygonF({QPointF(at.x(), at.y() - radius * 1.3), QPointF(at.x() + radius, at.y()),
                     QPointF(at.x(), at.y() + radius * 1.3), QPointF(at.x() - radius, at.y())}));
  }
}

struct LegendItem {
  std::string label;
  QPen pen;
  bool line = true;
  bool marker = false;
  int shape = 0;
  QColor fill;
};

QPen series_pen(const Series& series, std::size_t index) {
  const int colour = series.colour >= 0 ? series.colour : static_cast<int>(index);
  const int dash = series.dash >= 0 ? series.dash : static_cast<int>(index);
  QPen pen(palette_colour(colour), kLineWidth);
  pen.setCapStyle(Qt::FlatCap);
  pen.setJoinStyle(Qt::RoundJoin);
  apply_dash(pen, dash);
  return pen;
}

QPen reference_pen() {
  QPen pen(QColor(90, 90, 90), 0.8);
  pen.setDashPattern({3.0, 3.0});
  return pen;
}

// Lays out the legend items in rows that fit `width`, returns the height used; draws them when
// `painter` is set.
double legend(QPainter* painter, const std::vector<LegendItem>& items, QPointF origin,
              double width) {
  if (items.empty()) return 0.0;
  const QFont font = report_font(kLabelFont);
  const QFontMetricsF metrics(font);
  constexpr double kSample = 16.0;
  constexpr double kGap = 10.0;
  const double row_height = metrics.height() + 1.0;
  double x = 0.0;
  double y = 0.0;
  if (painter) painter->setFont(font);
  for (const auto& item : items) {
    const double item_width = kSample + 3.0 + metrics.horizontalAdvance(qs(item.label));
    if (x > 0.0 && x + item_width > width) {
      x = 0.0;
      y += row_height;
    }
    if (painter) {
      const double mid = origin.y() + y + row_height / 2.0;
      const double left = origin.x() + x;
      if (item.line) {
        painter->setPen(item.pen);
        painter->drawLine(QPointF(left, mid), QPointF(left + kSample, mid));
      }
      if (item.marker) {
        QPen outline(item.pen.color(), 0.6);
        painter->setPen(outline);
        painter->setBrush(item.fill);
        draw_marker(*painter, QPointF(left + kSample / 2.0, mid), item.shape, 2.3);
        painter->setBrush(Qt::NoBrush);
      }
      painter->setPen(Qt::black);
      painter->drawText(QRectF(left + kSample + 3.0, origin.y() + y, width, row_height),
                        Qt::AlignLeft | Qt::AlignVCenter, qs(item.label));
    }
    x += item_width + kGap;
  }
  return y + row_height;
}

void draw_title(QPainter& painter, const std::string& title, QRectF& area) {
  if (title.empty()) return;
  // A title wider than its panel is set smaller (down to 6 pt), then elided, never clipped.
  QFont font = report_font(kTitleFont, true);
  for (int size = kTitleFont - 1;
       size >= 6 && QFontMetricsF(font).horizontalAdvance(qs(title)) > area.width(); --size)
    font = report_font(size, true);
  const QFontMetricsF metrics(font);
  const QFontMetricsF full(report_font(kTitleFont, true));
  painter.setFont(font);
  painter.setPen(Qt::black);
  painter.drawText(QRectF(area.left(), area.top(), area.width(), full.height()),
                   Qt::AlignHCenter | Qt::AlignVCenter,
                   metrics.elidedText(qs(title), Qt::ElideRight, area.width()));
  area.setTop(area.top() + full.height() + 2.0);
}

double widest(const std::vector<std::string>& labels, const QFontMetricsF& metrics) {
  double width = 0.0;
  for (const auto& label : labels) width = std::max(width, metrics.horizontalAdvance(qs(label)));
  return width;
}

// Lays out and, when `painter` is set, draws one x-y panel; returns the width left of the frame
// (the y-axis title and tick labels), at least `min_left`, so that stacked panels can align
// their frames.
double draw_xy(QPainter* painter, const XYPlot& plot, QRectF area, double min_left) {
  area.adjust(kPad, kPad, -kPad, -kPad);
  if (painter) {
    draw_title(*painter, plot.title, area);
  } else if (!plot.title.empty()) {
    area.setTop(area.top() + QFontMetricsF(report_font(kTitleFont, true)).height() + 2.0);
  }

  std::vector<LegendItem> items;
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const Series& s = plot.series[i];
    if (s.label.empty()) continue;
    LegendItem item;
    item.label = s.label;
    item.pen = series_pen(s, i);
    item.line = s.style != SeriesStyle::Markers;
    item.marker = s.style != SeriesStyle::Line;
    item.shape = static_cast<int>(i);
    item.fill = item.pen.color();
    items.push_back(item);
  }

  const QFont tick_font = report_font(kTickFont);
  const QFontMetricsF tick_metrics(tick_font);
  const QFont label_font = report_font(kLabelFont);
  const QFontMetricsF label_metrics(label_font);

  std::vector<double> xs;
  std::vector<double> ys;
  for (const auto& s : plot.series) {
    xs.insert(xs.end(), s.x.begin(), s.x.end());
    ys.insert(ys.end(), s.y.begin(), s.y.end());
  }
  for (const auto& ref : plot.references) ys.push_back(ref.value);

  const double legend_height = legend(nullptr, items, area.topLeft(), area.width());
  const double x_target = std::max(3, static_cast<int>(area.width() / 70.0));
  const double y_target = std::max(3, static_cast<int>((area.height() - legend_height) / 35.0));
  const Ticks x_ticks = axis_ticks(plot.x, xs, static_cast<int>(x_target));
  const Ticks y_ticks = axis_ticks(plot.y, ys, static_cast<int>(y_target));

  const double y_label_width = plot.y.label.empty() ? 0.0 : label_metrics.height() + 3.0;
  const double left =
      std::max(min_left, y_label_width + widest(y_ticks.labels, tick_metrics) + kTickLength + 3.0);
  const double bottom = kTickLength + tick_metrics.height() + 2.0 +
                        (plot.x.label.empty() ? 0.0 : label_metrics.height() + 1.0);
  const double right = x_ticks.labels.empty()
                           ? 2.0
                           : tick_metrics.horizontalAdvance(qs(x_ticks.labels.back())) / 2.0;
  const double top = legend_height + (items.empty() ? 0.0 : 3.0) + tick_metrics.height() / 2.0;
  const QRectF frame(area.left() + left, area.top() + top, area.width() - left - right,
                     area.height() - top - bottom);
  if (!painter || frame.width() <= 10.0 || frame.height() <= 10.0) return left;  // no room

  legend(painter, items, area.topLeft(), area.width());

  auto px = [&](double v) { return x_ticks.map(v, frame.left(), frame.right()); };
  auto py = [&](double v) { return y_ticks.map(v, frame.bottom(), frame.top()); };

  // Grid and ticks.
  QPen grid(QColor(221, 221, 221), 0.4);
  QPen tick_pen(QColor(40, 40, 40), kFrameWidth);
  painter->setFont(tick_font);
  for (std::size_t i = 0; i < x_ticks.values.size(); ++i) {
    const double x = px(x_ticks.values[i]);
    painter->setPen(grid);
    painter->drawLine(QPointF(x, frame.top()), QPointF(x, frame.bottom()));
    painter->setPen(tick_pen);
    painter->drawLine(QPointF(x, frame.bottom()), QPointF(x, frame.bottom() + kTickLength));
    painter->setPen(Qt::black);
    painter->drawText(
        QRectF(x - 60.0, frame.bottom() + kTickLength + 1.0, 120.0, tick_metrics.height()),
        Qt::AlignHCenter | Qt::AlignTop, qs(x_ticks.labels[i]));
  }
  for (std::size_t i = 0; i < y_ticks.values.size(); ++i) {
    const double y = py(y_ticks.values[i]);
    painter->setPen(grid);
    painter->drawLine(QPointF(frame.left(), y), QPointF(frame.right(), y));
    painter->setPen(tick_pen);
    painter->drawLine(QPointF(frame.left() - kTickLength, y), QPointF(frame.left(), y));
    painter->setPen(Qt::black);
    painter->drawText(QRectF(area.left(), y - tick_metrics.height() / 2.0, left - kTickLength - 2.0,
                             tick_metrics.height()),
                      Qt::AlignRight | Qt::AlignVCenter, qs(y_ticks.labels[i]));
  }

  // Axis titles.
  painter->setFont(label_font);
  painter->setPen(Qt::black);
  if (!plot.x.label.empty()) {
    painter->drawText(QRectF(frame.left(), area.bottom() - label_metrics.height(), frame.width(),
                             label_metrics.height()),
                      Qt::AlignHCenter | Qt::AlignBottom, qs(axis_title(plot.x)));
  }
  if (!plot.y.label.empty()) {
    painter->save();
    painter->translate(area.left(), frame.center().y());
    painter->rotate(-90.0);
    painter->drawText(QRectF(-frame.height() / 2.0, 0.0, frame.height(), label_metrics.height()),
                      Qt::AlignHCenter | Qt::AlignTop, qs(axis_title(plot.y)));
    painter->restore();
  }

  // Reference lines, then the data (all inside the frame by construction of the ticks).
  painter->setRenderHint(QPainter::Antialiasing, true);
  painter->setFont(tick_font);
  // Labels at the right end, above their line (below it along the top of the frame); a label
  // that would overlap one already placed moves left of it, so close lines keep both readable.
  std::vector<QRectF> placed;
  for (const auto& ref : plot.references) {
    if (!std::isfinite(ref.value)) continue;
    const double y = py(ref.value);
    painter->setPen(reference_pen());
    painter->drawLine(QPointF(frame.left(), y), QPointF(frame.right(), y));
    if (ref.label.empty()) continue;
    const double h = tick_metrics.height();
    const double w = tick_metrics.horizontalAdvance(qs(ref.label)) + 2.0;
    const double label_top = y - h - 1.0 < frame.top() ? y + 1.0 : y - h - 1.0;
    QRectF box(frame.right() - 3.0 - w, label_top, w, h);
    for (bool moved = true; moved;) {
      moved = false;
      for (const auto& other : placed) {
        if (box.intersects(other)) {
          box.moveRight(other.left() - 6.0);
          moved = true;
        }
      }
    }
    placed.push_back(box);
    painter->setPen(QColor(70, 70, 70));
    painter->drawText(box, Qt::AlignRight | Qt::AlignVCenter, qs(ref.label));
  }
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const Series& s = plot.series[i];
    const QPen pen = series_pen(s, i);
    const std::size_t n = std::min(s.x.size(), s.y.size());
    auto valid = [&](std::size_t k) {
      return std::isfinite(s.x[k]) && std::isfinite(s.y[k]) && (!plot.x.log || s.x[k] > 0.0) &&
             (!plot.y.log || s.y[k] > 0.0);
    };
    if (s.style != SeriesStyle::Markers) {
      QPainterPath path;
      bool open = false;
      for (std::size_t k = 0; k < n; ++k) {
        if (!valid(k)) {
          open = false;
          continue;
        }
        const QPointF p(px(s.x[k]), py(s.y[k]));
        if (open) {
          path.lineTo(p);
        } else {
          path.moveTo(p);
          open = true;
        }
      }
      painter->setPen(pen);
      painter->setBrush(Qt::NoBrush);
      painter->drawPath(path);
    }
    if (s.style != SeriesStyle::Line) {
      painter->setPen(QPen(pen.color().darker(130), 0.6));
      painter->setBrush(pen.color());
      for (std::size_t k = 0; k < n; ++k) {
        if (valid(k))
          draw_marker(*painter, QPointF(px(s.x[k]), py(s.y[k])), static_cast<int>(i), 2.3);
      }
      painter->setBrush(Qt::NoBrush);
    }
  }
  painter->setPen(QPen(QColor(40, 40, 40), kFrameWidth));
  painter->setBrush(Qt::NoBrush);
  painter->drawRect(frame);
  return left;
}

// A viridis-like scale through five anchors of matplotlib's viridis (dark blue-violet to yellow);
// its lightness rises monotonically, so the order survives grey print.
QColor scale_colour(double t) {
  static const QColor anchors[] = {QColor(0x44, 0x01, 0x54), QColor(0x3B, 0x52, 0x8B),
                                   QColor(0x21, 0x90, 0x8C), QColor(0x5D, 0xC8, 0x63),
                                   QColor(0xFD, 0xE7, 0x25)};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  auto mix = [&](int a, int b) { return static_cast<int>(std::lround(a + f * (b - a))); };
  return QColor(mix(anchors[i].red(), anchors[i + 1].red()),
                mix(anchors[i].green(), anchors[i + 1].green()),
                mix(anchors[i].blue(), anchors[i + 1].blue()));
}

void draw_heatmap(QPainter& painter, const Heatmap& map, QRectF area) {
  area.adjust(kPad, kPad, -kPad, -kPad);
  draw_title(painter, map.title, area);
  const QFont tick_font = report_font(kTickFont);
  const QFontMetricsF tick_metrics(tick_font);
  const QFont label_font = report_font(kLabelFont);
  const QFontMetricsF label_metrics(label_font);

  const std::size_t rows = map.y_labels.size();
  const std::size_t cols = map.x_labels.size();
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const auto& row : map.values) {
    for (double v : row) {
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    }
  }
  if (lo <= hi && map.scale_min) lo = std::min(lo, *map.scale_min);
  if (lo <= hi && map.scale_max) hi = std::max(hi, *map.scale_max);
  const bool any = lo <= hi;
  const std::string lo_text = any ? format_fixed(lo, map.digits) : "n/a";
  const std::string hi_text = any ? format_fixed(hi, map.digits) : "n/a";

  constexpr double kBarWidth = 8.0;
  const double y_label_width = map.y.label.empty() ? 0.0 : label_metrics.height() + 3.0;
  const double left = y_label_width + widest(map.y_labels, tick_metrics) + 4.0;
  const double right = 6.0 + kBarWidth + 3.0 +
                       std::max(tick_metrics.horizontalAdvance(qs(lo_text)),
                                tick_metrics.horizontalAdvance(qs(hi_text)));
  const double bottom =
      tick_metrics.height() + 3.0 + (map.x.label.empty() ? 0.0 : label_metrics.height() + 1.0);
  const QRectF grid(area.left() + left, area.top() + 2.0, area.width() - left - right,
                    area.height() - bottom - 2.0);
  if (rows == 0 || cols == 0 || grid.width() <= 10.0 || grid.height() <= 10.0) return;
  const double cw = grid.width() / static_cast<double>(cols);
  const double ch = grid.height() / static_cast<double>(rows);

  painter.setFont(tick_font);
  for (std::size_t r = 0; r < rows; ++r) {
    const double top = grid.bottom() - (r + 1) * ch;  // row 0 at the bottom
    for (std::size_t c = 0; c < cols; ++c) {
      const double v = r < map.values.size() && c < map.values[r].size()
                           ? map.values[r][c]
                           : std::numeric_limits<double>::quiet_NaN();
      const QRectF cell(grid.left() + c * cw, top, cw, ch);
      QColor fill = Qt::white;
      QColor text = Qt::black;
      if (std::isfinite(v)) {
        fill = scale_colour(hi > lo ? (v - lo) / (hi - lo) : 0.5);
        text = fill.lightnessF() < 0.55 ? Qt::white : Qt::black;
      }
      painter.setPen(QPen(Qt::white, 0.8));
      painter.setBrush(fill);
      painter.drawRect(cell);
      painter.setPen(text);
      painter.drawText(cell, Qt::AlignCenter,
                       qs(std::isfinite(v) ? format_fixed(v, map.digits) : "n/a"));
    }
    painter.setPen(Qt::black);
    painter.drawText(QRectF(area.left(), top, left - 4.0, ch), Qt::AlignRight | Qt::AlignVCenter,
                     qs(map.y_labels[r]));
  }
  painter.setBrush(Qt::NoBrush);
  for (std::size_t c = 0; c < cols; ++c) {
    painter.drawText(QRectF(grid.left() + c * cw, grid.bottom() + 2.0, cw, tick_metrics.height()),
                     Qt::AlignHCenter | Qt::AlignTop, qs(map.x_labels[c]));
  }
  // Colour bar: low at the bottom, high at the top, with its two end values.
  const QRectF bar(grid.right() + 6.0, grid.top(), kBarWidth, grid.height());
  constexpr int kSteps = 32;
  painter.setPen(Qt::NoPen);
  for (int i = 0; i < kSteps; ++i) {
    const double h = bar.height() / kSteps;
    painter.setBrush(scale_colour((i + 0.5) / kSteps));
    painter.drawRect(QRectF(bar.left(), bar.bottom() - (i + 1) * h, bar.width(), h + 0.3));
  }
  painter.setBrush(Qt::NoBrush);
  painter.setPen(QPen(QColor(40, 40, 40), 0.5));
  painter.drawRect(bar);
  painter.setPen(Qt::black);
  painter.drawText(QRectF(bar.right() + 3.0, bar.top(), right, tick_metrics.height()),
                   Qt::AlignLeft | Qt::AlignTop, qs(hi_text));
  painter.drawText(
      QRectF(bar.right() + 3.0, bar.bottom() - tick_metrics.height(), right, tick_metrics.height()),
      Qt::AlignLeft | Qt::AlignBottom, qs(lo_text));

  painter.setFont(label_font);
  if (!map.x.label.empty()) {
    painter.drawText(QRectF(grid.left(), area.bottom() - label_metrics.height(), grid.width(),
                            label_metrics.height()),
                     Qt::AlignHCenter | Qt::AlignBottom, qs(axis_title(map.x)));
  }
  if (!map.y.label.empty()) {
    painter.save();
    painter.translate(area.left(), grid.center().y());
    painter.rotate(-90.0);
    painter.drawText(QRectF(-grid.height() / 2.0, 0.0, grid.height(), label_metrics.height()),
                     Qt::AlignHCenter | Qt::AlignTop, qs(axis_title(map.y)));
    painter.restore();
  }
}

}  // namespace

QFont report_font(int size_pt, bool bold, bool monospace) {
  QFont font(monospace ? QStringLiteral("DejaVu Sans Mono") : QStringLiteral("DejaVu Sans"));
  font.setPixelSize(size_pt);
  font.setBold(bold);
  // Unhinted outlines scale linearly, so text measured here has the same size on every device.
  font.setHintingPreference(QFont::PreferNoHinting);
  font.setStyleHint(monospace ? QFont::Monospace : QFont::SansSerif);
  return font;
}

void draw_figure(QPainter& painter, const Figure& figure, const QRectF& target) {
  const double width = figure.width_pt;
  const double height = figure.height_pt();
  const double scale = std::min(target.width() / width, target.height() / height);
  painter.save();
  painter.translate(target.topLeft());
  painter.scale(scale, scale);
  painter.setRenderHint(QPainter::Antialiasing, true);
  painter.setRenderHint(QPainter::TextAntialiasing, true);
  painter.fillRect(QRectF(0.0, 0.0, width, height), Qt::white);
  const int per_row = std::max(1, figure.columns);
  const double panel_width = width / per_row;
  auto area_of = [&](std::size_t i) {
    const int row = static_cast<int>(i) / per_row;
    const int col = static_cast<int>(i) % per_row;
    return QRectF(col * panel_width, row * figure.panel_height_pt, panel_width,
                  figure.panel_height_pt);
  };
  // x-y panels stacked in one grid column share the left edge of their frames.
  std::vector<double> left(static_cast<std::size_t>(per_row), 0.0);
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    if (const auto* xy = std::get_if<XYPlot>(&figure.panels[i])) {
      double& l = left[i % static_cast<std::size_t>(per_row)];
      l = std::max(l, draw_xy(nullptr, *xy, area_of(i), 0.0));
    }
  }
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const QRectF area = area_of(i);
    if (const auto* xy = std::get_if<XYPlot>(&figure.panels[i])) {
      draw_xy(&painter, *xy, area, left[i % static_cast<std::size_t>(per_row)]);
    } else {
      draw_heatmap(painter, std::get<Heatmap>(figure.panels[i]), area);
    }
  }
  painter.restore();
}

}  // namespace anemone::reports::detail
