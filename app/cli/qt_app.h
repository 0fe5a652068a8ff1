#pragma once
// The commands that run Qt threads (live, record, replay) need a QCoreApplication; tests that
// call them in-process may already have one.

#include <QCoreApplication>

#include <clocale>
#include <memory>

namespace palpation::cli {

// A QCoreApplication when none exists yet (null otherwise); keep it for the command's run.
// Qt adopts the user's locale on construction: LC_NUMERIC goes back to "C", so the files'
// numbers never follow it.
inline std::unique_ptr<QCoreApplication> core_app_if_none() {
  if (QCoreApplication::instance()) return nullptr;
  static int argc = 1;
  static char name[] = "palpation";
  static char* argv[] = {name, nullptr};
  auto app = std::make_unique<QCoreApplication>(argc, argv);
  std::setlocale(LC_NUMERIC, "C");
  return app;
}

}  // namespace palpation::cli
