// `palpation calibrate` end to end: bad input (the real chessboard set and the SurgT import are
// in calibration_cli_realdata_test.cpp, label realdata).
#include "calibrate_cli.h"

#include <algorithm>

namespace palpation::cli {
namespace {

using namespace test;

TEST_F(CalibrateCli, BadInputIsAOneLineErrorWithExitCode2) {
  auto expect_usage_error = [&](const CommandArgs& a, const std::string& needle) {
    CliRun r = calibrate(a);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_TRUE(r.out.empty());
  };
  expect_usage_error({"--left", "a*", "--right", "b*", "--square", "1"}, "--out");
  expect_usage_error({"--left", path("l*.png"), "--right", path("r*.png"), "--square", "1", "--out", path("o.yaml")},
                     "no file matches");
  expect_usage_error({"--left", "x", "--right", "y", "--square", "1", "--board", "7by5", "--out", path("o.yaml")},
                     "COLSxROWS");
  expect_usage_error({"--left", "x", "--right", "y", "--out", path("o.yaml")}, "--square");
  expect_usage_error({"--left", "x", "--right", "y", "--square", "-3", "--out", path("o.yaml")}, "--square");
  expect_usage_error({"--opencv-intrinsics", path("none.yml"), "--out", path("o.yaml")}, "--image-size");
  expect_usage_error({"--ros-left", path("l.yaml"), "--ros-right", path("r.yaml"), "--out", path("o.yaml")},
                     "no such file");
  EXPECT_FALSE(fs::exists(path("o.yaml")));
}

}  // namespace
}  // namespace palpation::cli
