#pragma once
// Shared by the `palpation calibrate` CLI tests (calibration_cli_test.cpp: bad input, no data;
// calibration_cli_realdata_test.cpp: the real chessboard set and the SurgT import).
#include "cli/commands.h"

#include <hal/session/json.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>

namespace palpation::cli::test {

namespace fs = std::filesystem;
inline const std::string kSet = std::string(PALPATION_SHARED_DATA_DIR) + "/opencv_stereo_chessboard_9x6";

struct CliRun {
  int code;
  std::string out, err;
};
inline CliRun calibrate(const CommandArgs& args) {
  std::ostringstream out, err;
  const int code = run_calibrate(args, out, err);
  return {code, out.str(), err.str()};
}

// A top-level number of the printed summary (NaN when it is missing, null or not JSON).
inline double json_number(const std::string& json, const std::string& key) {
  const auto doc = hal::json::parse(json);
  if (!doc) return std::nan("");
  const hal::json::Value* v = hal::json::find(*doc, key);
  return v && v->is_number() ? v->get<double>() : std::nan("");
}

class CalibrateCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("palpation_calibrate_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& n) const { return (dir_ / n).string(); }
  fs::path dir_;
};

}  // namespace palpation::cli::test
