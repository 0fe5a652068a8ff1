#include <pipeline/data_files.h>

#include <QDir>
#include <QStandardPaths>

#include <cstdlib>
#include <filesystem>

// Set for this file only (src/pipeline/CMakeLists.txt): PALPATION_DATA_FROM_BINDIR (the
// install's data folder relative to its bin folder, "../share/palpation"),
// PALPATION_INSTALL_DATA_DIR (absolute, for the configured prefix), PALPATION_BUILD_DIR and
// PALPATION_SOURCE_DIR (the build-tree fallback).

namespace palpation::pipeline {
namespace {

namespace fs = std::filesystem;

fs::path executable_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return exe.parent_path();
}

// `p` is `dir` or inside it (both resolved: symlinks, "..").
bool is_inside(const fs::path& p, const fs::path& dir) {
  std::error_code ec;
  const fs::path a = fs::weakly_canonical(p, ec);
  if (ec) return false;
  const fs::path b = fs::weakly_canonical(dir, ec);
  if (ec || b.empty()) return false;
  auto ia = a.begin();
  for (auto ib = b.begin(); ib != b.end(); ++ib, ++ia) {
    if (ib->empty()) continue;  // trailing separator
    if (ia == a.end() || *ia != *ib) return false;
  }
  return true;
}

bool is_dir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

}  // namespace

std::string data_dir() {
  if (const char* env = std::getenv("PALPATION_DATA_DIR"); env && *env) return env;
  const fs::path exe_dir = executable_dir();
  fs::path installed;
  if (!exe_dir.empty()) {
    installed = (exe_dir / PALPATION_DATA_FROM_BINDIR).lexically_normal();
    if (is_dir(installed)) return installed.string();
    if (is_inside(exe_dir, PALPATION_BUILD_DIR)) return (fs::path(PALPATION_SOURCE_DIR) / "data").string();
  }
  const fs::path configured = PALPATION_INSTALL_DATA_DIR;
  if (is_dir(configured) || installed.empty()) return configured.string();
  return installed.string();
}

std::string data_file(const std::string& relative) { return (fs::path(data_dir()) / relative).string(); }

std::string default_calibration_file() { return data_file("calib/sim_rig.yaml"); }

std::string user_calibration_dir() {
  QString base = QStandardPaths::writableLocation(QStandardPaths::GenericDataLocation);
  if (base.isEmpty()) base = QDir::homePath() + "/.local/share";
  return (fs::path(base.toStdString()) / "palpation" / "calib").string();
}

}  // namespace palpation::pipeline
