// PDF: the paginated report on A4, drawn with QPdfWriter and the same figure code as every
// other format. Layout in points: 56 pt margins, blocks stacked top to bottom, a block that does
// not fit starts a new page (a long table continues on the next page, its header repeated).
#include <QBuffer>
#include <QByteArray>
#include <QFontMetricsF>
#include <QPageLayout>
#include <QPageSize>
#include <QPainter>
#include <QPdfWriter>
#include <algorithm>

#include "anemone/reports/render.hpp"
#include "anemone/schema/error.hpp"
#include "anemone/schema/numbers.hpp"
#include "draw.hpp"
#include "writer_support.hpp"

namespace anemone::reports::detail {
namespace {

constexpr double kPageWidth = 595.28;  // A4 in points, portrait
constexpr double kPageHeight = 841.89;
constexpr double kMargin = 56.0;
constexpr int kResolution = 720;  // device units per inch; drawing is in points

QString qs(const std::string& text) { return QString::fromStdString(text); }

class Pages {
 public:
  Pages(QPdfWriter& writer, QPainter& painter, bool landscape)
      : writer_(writer), painter_(painter), landscape_(landscape) {
    painter_.scale(kResolution / 72.0, kResolution / 72.0);
    footer();
  }

  double y = kMargin;

  double page_width() const { return landscape_ ? kPageHeight : kPageWidth; }
  double page_height() const { return landscape_ ? kPageWidth : kPageHeight; }
  double content_width() const { return page_width() - 2 * kMargin; }
  double bottom() const { return page_height() - kMargin; }
  bool landscape() const { return landscape_; }

  void ensure(double height) {
    if (y + height > bottom() && y > kMargin) new_page();
  }

  void new_page() {
    writer_.newPage();
    y = kMargin;
    ++page_;
    footer();
  }

  // Continues on a new page of the other orientation (a table too wide for a portrait page);
  // the current page is left as it is.
  void turn(bool landscape) {
    if (landscape == landscape_) return;
    landscape_ = landscape;
    writer_.setPageOrientation(landscape ? QPageLayout::Landscape : QPageLayout::Portrait);
    new_page();
  }

  // Word-wrapped text across the content width; returns nothing, advances y.
  void text(const std::string& content, const QFont& font, double space_after,
            int flags = Qt::TextWordWrap) {
    const QFontMetricsF metrics(font);
    const QRectF bounds = metrics.boundingRect(QRectF(0, 0, content_width(), 1e6),
                                               flags | Qt::AlignLeft, qs(content));
    if (bounds.height() > bottom() - kMargin) {
      // Taller than a page (a long spec): draw it line by line.
      const QStringList lines = qs(content).split('\n');
      for (const auto& line : lines) text(line.toStdString(), font, 0.0, flags);
      y += space_after;
      return;
    }
    ensure(bounds.height());
    painter_.setFont(font);
    painter_.setPen(Qt::black);
    painter_.drawText(QRectF(kMargin, y, content_width(), bounds.height() + 1.0),
                      flags | Qt::AlignLeft | Qt::AlignTop, qs(content));
    y += bounds.height() + space_after;
  }

  QPainter& painter() { return painter_; }

 private:
  void footer() {
    painter_.setFont(report_font(7));
    painter_.setPen(QColor(90, 90, 90));
    painter_.drawText(QRectF(kMargin, page_height() - kMargin + 16.0, content_width(), 12.0),
                      Qt::AlignHCenter | Qt::AlignTop, qs(format_int(page_)));
  }

  QPdfWriter& writer_;
  QPainter& painter_;
  int page_ = 1;
  bool landscape_;
};

std::string cell_text(const Cell& cell) {
  std::string text = format_cell(cell);
  if (cell.flagged) text += " \u2020";
  return text;
}

constexpr int kTableFont = 8;  // pt, before a wide table is scaled down

std::string unit_line(const Column& column) {
  return column.unit.empty() ? std::string() : "[" + column.unit + "]";
}

// Each column's width at kTableFont in points (header, unit line and every cell, plus padding).
std::vector<double> column_widths(const Table& table) {
  const QFontMetricsF regular_metrics(report_font(kTableFont));
  const QFontMetricsF bold_metrics(report_font(kTableFont, true));
  std::vector<double> widths(table.columns.size(), 0.0);
  for (std::size_t c = 0; c < table.columns.size(); ++c) {
    const Column& column = table.columns[c];
    widths[c] = std::max(bold_metrics.horizontalAdvance(qs(column.header)),
                         bold_metrics.horizontalAdvance(qs(unit_line(column))));
    for (const auto& row : table.rows) {
      const Cell& cell = row.at(c);
      widths[c] = std::max(
          widths[c],
          (cell.bold ? bold_metrics : regular_metrics).horizontalAdvance(qs(cell_text(cell))));
    }
    widths[c] += kTableFont;  // padding, half on each side
  }
  return widths;
}

// A table that a portrait page would shrink below 70 % (its 8 pt text below 5.6 pt) gets
// landscape pages of its own (the architecture table of a sweep with three horizons and two
// outputs), then portrait resumes; a narrower one is scaled down where it stands.
bool needs_landscape(const Table& table) {
  double total = 0.0;
  for (double w : column_widths(table)) total += w;
  return total * 0.7 > kPageWidth - 2 * kMargin;
}

void draw_table(Pages& pages, const Table& table) {
  const auto groups = column_groups(table);
  // Laid out at 8 pt in "table units", headers on two lines (name, then [unit]); a table wider
  // than the text is drawn scaled down as a whole, so nothing is clipped and columns stay aligned.
  constexpr int kSize = kTableFont;
  const QFont regular = report_font(kSize);
  const QFont bold = report_font(kSize, true);
  const QFontMetricsF regular_metrics(regular);
  const std::vector<double> widths = column_widths(table);
  bool any_unit = false;
  for (const auto& column : table.columns) any_unit = any_unit || !column.unit.empty();
  double total = 0.0;
  for (double w : widths) total += w;
  if (needs_landscape(table)) pages.turn(true);  // no-op when its section's heading turned it
  if (!table.caption.empty()) pages.text(table.caption, report_font(9), 4.0);
  const double scale = std::min(1.0, pages.content_width() / total);
  const double row_height = regular_metrics.height() + 2.0;
  QPainter& painter = pages.painter();

  auto column_x = [&](std::size_t c) {
    double x = 0.0;
    for (std::size_t k = 0; k < c; ++k) x += widths[k];
    return x;
  };
  // Runs `paint` in table units on a strip `height` table units high at the current y.
  auto strip = [&](double height, const auto& paint) {
    painter.save();
    painter.translate(kMargin, pages.y);
    painter.scale(scale, scale);
    paint();
    painter.restore();
    pages.y += height * scale;
  };
  auto rule = [&](double thickness) {
    strip(thickness + 1.5, [&] {
      painter.setPen(QPen(Qt::black, thickness));
      painter.drawLine(QPointF(0.0, thickness / 2.0), QPointF(total, thickness / 2.0));
    });
  };
  auto header = [&]() {
    rule(1.0);
    if (!groups.empty()) {
      strip(row_height + 1.0, [&] {
        painter.setFont(bold);
        std::size_t c = 0;
        for (const auto& [group, span] : groups) {
          double width = 0.0;
          for (int k = 0; k < span; ++k) width += widths[c + k];
          if (!group.empty()) {
            painter.setPen(Qt::black);
            painter.drawText(QRectF(column_x(c), 0.0, width, row_height), Qt::AlignCenter,
                             qs(group));
            painter.setPen(QPen(Qt::black, 0.4));
            painter.drawLine(QPointF(column_x(c) + 2.0, row_height),
                             QPointF(column_x(c) + width - 2.0, row_height));
          }
          c += static_cast<std::size_t>(span);
        }
      });
    }
    const double lines = any_unit ? 2.0 : 1.0;
    strip(row_height * lines, [&] {
      painter.setFont(bold);
      painter.setPen(Qt::black);
      for (std::size_t c = 0; c < table.columns.size(); ++c) {
        const int align = table.columns[c].numeric ? Qt::AlignRight : Qt::AlignLeft;
        const QRectF cell(column_x(c) + kSize / 2.0, 0.0, widths[c] - kSize, row_height);
        painter.drawText(cell, align | Qt::AlignVCenter, qs(table.columns[c].header));
        if (any_unit) {
          painter.drawText(cell.translated(0.0, row_height), align | Qt::AlignVCenter,
                           qs(unit_line(table.columns[c])));
        }
      }
    });
    rule(0.5);
  };

  pages.ensure(row_height * scale * (groups.empty() ? 4 : 5));
  header();
  for (const auto& row : table.rows) {
    if (pages.y + row_height * scale > pages.bottom()) {
      rule(1.0);
      pages.new_page();
      header();
    }
    strip(row_height, [&] {
      painter.setPen(Qt::black);
      for (std::size_t c = 0; c < table.columns.size(); ++c) {
        const Cell& cell = row.at(c);
        painter.setFont(cell.bold ? bold : regular);
        const int align = table.columns[c].numeric ? Qt::AlignRight : Qt::AlignLeft;
        painter.drawText(QRectF(column_x(c) + kSize / 2.0, 0.0, widths[c] - kSize, row_height),
                         align | Qt::AlignVCenter, qs(cell_text(cell)));
      }
    });
  }
  rule(1.0);
  for (const auto& note : table.notes) pages.text(note, report_font(7), 1.0);
  pages.y += 10.0;
  if (pages.landscape()) pages.turn(false);
}

// A rough height of a block, so that a section heading is never left alone at a page's foot.
double estimated_height(const Pages& pages, const Block& block) {
  if (const auto* figure = std::get_if<Figure>(&block)) {
    const double scale = std::min(1.0, pages.content_width() / figure->width_pt);
    return std::min(figure->height_pt() * scale, pages.bottom() - kMargin - 40.0) + 30.0;
  }
  if (const auto* table = std::get_if<Table>(&block))
    return std::min(300.0, 12.0 * static_cast<double>(table->rows.size() + 4));
  return 40.0;
}

void draw_figure_block(Pages& pages, const Figure& figure) {
  const double scale = std::min({1.0, pages.content_width() / figure.width_pt,
                                 (pages.bottom() - kMargin - 40.0) / figure.height_pt()});
  const double width = figure.width_pt * scale;
  const double height = figure.height_pt() * scale;
  const QFont caption = report_font(8);
  const double caption_height = QFontMetricsF(caption)
                                    .boundingRect(QRectF(0, 0, pages.content_width(), 1e6),
                                                  Qt::TextWordWrap, qs(figure.caption))
                                    .height();
  pages.ensure(height + caption_height + 4.0);
  draw_figure(pages.painter(), figure,
              QRectF(kMargin + (pages.content_width() - width) / 2.0, pages.y, width, height));
  pages.y += height + 3.0;
  pages.text(figure.caption, caption, 12.0);
}

class PdfWriter final : public Writer {
 public:
  Format format() const override { return Format::Pdf; }
  void write(const Document& document, FileSink& sink) const override {
    ensure_qt();
    QByteArray bytes;
    QBuffer buffer(&bytes);
    buffer.open(QIODevice::WriteOnly);
    {
      QPdfWriter writer(&buffer);
      writer.setCreator(QStringLiteral("anemone"));
      writer.setTitle(qs(document.title));
      // A document whose first table needs a landscape page and comes after text alone (a
      // sweep report's summary, then its architecture table) opens in landscape, so that its
      // first page is not left nearly empty.
      bool open_landscape = false;
      for (const auto& section : document.sections) {
        const auto first =
            std::find_if(section.blocks.begin(), section.blocks.end(),
                         [](const Block& b) { return !std::holds_alternative<Paragraph>(b); });
        if (first == section.blocks.end()) continue;
        const auto* table = std::get_if<Table>(&*first);
        open_landscape = table && needs_landscape(*table);
        break;
      }
      writer.setPageLayout(QPageLayout(
          QPageSize(QPageSize::A4), open_landscape ? QPageLayout::Landscape : QPageLayout::Portrait,
          QMarginsF(0, 0, 0, 0), QPageLayout::Point));
      writer.setResolution(kResolution);
      QPainter painter;
      if (!painter.begin(&writer)) throw Error("cannot draw the PDF report");
      painter.setRenderHint(QPainter::Antialiasing, true);
      Pages pages(writer, painter, open_landscape);
      pages.text(document.title, report_font(16, true), 14.0);
      for (const auto& section : document.sections) {
        // A heading stays with (the start of) its first block, on a landscape page with it.
        if (!section.blocks.empty()) {
          const auto* first = std::get_if<Table>(&section.blocks.front());
          if (first && needs_landscape(*first)) pages.turn(true);
        }
        pages.ensure(24.0 +
                     (section.blocks.empty() ? 0.0 : estimated_height(pages, section.blocks[0])));
        pages.text(section.title, report_font(12, true), 6.0);
        for (const auto& block : section.blocks) {
          if (const auto* p = std::get_if<Paragraph>(&block)) {
            if (p->preformatted) {
              pages.text(p->text, report_font(7, false, true), 8.0, 0);
            } else {
              pages.text(p->text, report_font(9), 6.0);
            }
          } else if (const auto* table = std::get_if<Table>(&block)) {
            draw_table(pages, *table);
          } else {
            draw_figure_block(pages, std::get<Figure>(block));
          }
        }
        pages.y += 6.0;
      }
      painter.end();
    }
    sink.write("report.pdf",
               std::string(bytes.constData(), static_cast<std::size_t>(bytes.size())));
  }
};

}  // namespace

std::unique_ptr<Writer> make_pdf_writer() { return std::make_unique<PdfWriter>(); }

}  // namespace anemone::reports::detail
