#pragma once
// `palpation surface` run in-process for the integration tests (simulated lung and the real
// clip): its exit code and what it printed, and a scratch folder per test process.
#include "cli/commands.h"

#include <filesystem>
#include <sstream>
#include <string>
#include <unistd.h>

namespace palpation::test {

struct SurfaceCliRun {
  int code = -1;
  std::string out, err;
};

inline SurfaceCliRun surface_cli(const cli::CommandArgs& args) {
  std::ostringstream out, err;
  SurfaceCliRun r;
  r.code = cli::run_surface(args, out, err);
  r.out = out.str();
  r.err = err.str();
  return r;
}

// An empty path (not created) under the temporary folder, in a folder of this process.
inline std::filesystem::path surface_scratch(const std::string& name) {
  namespace fs = std::filesystem;
  fs::path p = fs::temp_directory_path() / ("palpation_surface_" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}

}  // namespace palpation::test
