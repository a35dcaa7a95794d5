// The process's QGuiApplication on the offscreen platform (render.hpp, ensure_qt).
#include <QGuiApplication>
#include <QtGlobal>
#include <clocale>
#include <cstdio>
#include <string>

#include "anemone/reports/render.hpp"

namespace anemone::reports {
namespace {

QtMessageHandler previous_handler = nullptr;

// Qt's offscreen start-up warns on stderr that XDG_RUNTIME_DIR is unset (always so under a
// service, cron, a container or ssh without a login session) and uses /tmp/runtime-USER: noise
// for a command that only draws files. Every other message goes where it went.
void quiet_handler(QtMsgType type, const QMessageLogContext& context, const QString& message) {
  if (type == QtWarningMsg && message.startsWith("QStandardPaths: XDG_RUNTIME_DIR not set")) return;
  if (previous_handler) {
    previous_handler(type, context, message);
  } else {
    std::fputs((message.toLocal8Bit() + '\n').constData(), stderr);
  }
}

}  // namespace

void ensure_qt() {
  if (QCoreApplication::instance() != nullptr) return;
  // Figures are drawn without a display; a user who names a platform keeps it.
  if (qEnvironmentVariableIsEmpty("QT_QPA_PLATFORM")) qputenv("QT_QPA_PLATFORM", "offscreen");
  // QGuiApplication keeps references to argc and argv for its whole life.
  static int argc = 1;
  static char name[] = "anemone";
  static char* argv[] = {name, nullptr};
  // Qt's constructor calls setlocale(LC_ALL, ""): put back what the program had, so that code
  // outside this library sees no change (ours never formats numbers through the locale).
  const char* current = std::setlocale(LC_ALL, nullptr);
  const std::string saved = current ? current : "C";
  // Deliberately never deleted: it must outlive every QFont and QImage the program makes, and
  // destroying it during static destruction races Qt's own global objects.
  previous_handler = qInstallMessageHandler(quiet_handler);
  // NOLINTBEGIN(clang-analyzer-cplusplus.NewDeleteLeaks): the leak is deliberate, see above
  new QGuiApplication(argc, argv);
  std::setlocale(LC_ALL, saved.c_str());
  // NOLINTEND(clang-analyzer-cplusplus.NewDeleteLeaks)
}

}  // namespace anemone::reports
