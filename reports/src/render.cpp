#include "anemone/reports/render.hpp"

#include <QBuffer>
#include <QByteArray>
#include <QImage>
#include <QPageLayout>
#include <QPageSize>
#include <QPainter>
#include <QPdfWriter>
#include <QSvgGenerator>
#include <cmath>

#include "anemone/reports/writers.hpp"
#include "anemone/schema/error.hpp"
#include "draw.hpp"

namespace anemone::reports {
namespace {

std::string bytes_of(const QByteArray& bytes) {
  return std::string(bytes.constData(), static_cast<std::size_t>(bytes.size()));
}

}  // namespace

std::string render_png(const Figure& figure, double dpi) {
  ensure_qt();
  const double scale = dpi / 72.0;
  const int width = static_cast<int>(std::ceil(figure.width_pt * scale));
  const int height = static_cast<int>(std::ceil(figure.height_pt() * scale));
  QImage image(width, height, QImage::Format_ARGB32_Premultiplied);
  if (image.isNull()) {
    throw Error("cannot allocate a figure of " + std::to_string(width) + " x " +
                std::to_string(height) + " pixels (" + figure.id + ")");
  }
  // The PNG says its true resolution, so that a paper's layout places it at its size in points.
  image.setDotsPerMeterX(static_cast<int>(std::lround(dpi / 0.0254)));
  image.setDotsPerMeterY(static_cast<int>(std::lround(dpi / 0.0254)));
  image.fill(Qt::white);
  {
    QPainter painter(&image);
    painter.scale(scale, scale);
    detail::draw_figure(painter, figure, QRectF(0.0, 0.0, figure.width_pt, figure.height_pt()));
  }
  QByteArray bytes;
  QBuffer buffer(&bytes);
  buffer.open(QIODevice::WriteOnly);
  if (!image.save(&buffer, "PNG")) throw Error("cannot encode figure " + figure.id + " as PNG");
  return bytes_of(bytes);
}

std::string render_svg(const Figure& figure) {
  ensure_qt();
  QByteArray bytes;
  QBuffer buffer(&bytes);
  buffer.open(QIODevice::WriteOnly);
  QSvgGenerator generator;
  generator.setOutputDevice(&buffer);
  generator.setResolution(72);  // one SVG user unit per point
  generator.setSize(QSize(static_cast<int>(std::ceil(figure.width_pt)),
                          static_cast<int>(std::ceil(figure.height_pt()))));
  generator.setViewBox(QRectF(0.0, 0.0, figure.width_pt, figure.height_pt()));
  // QSvgGenerator writes <title> and <desc> verbatim (Qt 6.4): escape them here.
  generator.setTitle(QString::fromStdString(escape_html(figure.id)));
  generator.setDescription(QString::fromStdString(escape_html(figure.caption)));
  {
    QPainter painter;
    if (!painter.begin(&generator)) throw Error("cannot draw figure " + figure.id + " as SVG");
    detail::draw_figure(painter, figure, QRectF(0.0, 0.0, figure.width_pt, figure.height_pt()));
    painter.end();
  }
  return bytes_of(bytes);
}

std::string render_pdf(const Figure& figure) {
  ensure_qt();
  QByteArray bytes;
  QBuffer buffer(&bytes);
  buffer.open(QIODevice::WriteOnly);
  {
    QPdfWriter writer(&buffer);
    writer.setCreator(QStringLiteral("anemone"));
    writer.setTitle(QString::fromStdString(figure.id));
    writer.setPageLayout(QPageLayout(QPageSize(QSizeF(figure.width_pt, figure.height_pt()),
                                               QPageSize::Point, QString(), QPageSize::ExactMatch),
                                     QPageLayout::Portrait, QMarginsF(0, 0, 0, 0),
                                     QPageLayout::Point));
    writer.setResolution(720);
    QPainter painter;
    if (!painter.begin(&writer)) throw Error("cannot draw figure " + figure.id + " as PDF");
    painter.scale(writer.resolution() / 72.0, writer.resolution() / 72.0);
    detail::draw_figure(painter, figure, QRectF(0.0, 0.0, figure.width_pt, figure.height_pt()));
    painter.end();
  }
  return bytes_of(bytes);
}

}  // namespace anemone::reports
