// `palpation calibrate` end to end: the real chessboard set, focus merging, and bad input.
#include "cli/commands.h"

#include <tracking/calibration_io.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

namespace palpation::cli {
namespace {

namespace fs = std::filesystem;
const std::string kSet = std::string(PALPATION_SHARED_DATA_DIR) + "/opencv_stereo_chessboard_9x6";

struct CliRun {
  int code;
  std::string out, err;
};
CliRun calibrate(const CommandArgs& args) {
  std::ostringstream out, err;
  const int code = run_calibrate(args, out, err);
  return {code, out.str(), err.str()};
}

double json_number(const std::string& json, const std::string& key) {
  const auto at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return std::nan("");
  return std::stod(json.substr(at + key.size() + 4));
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

TEST_F(CalibrateCli, CalibratesTheRealSetAndMergesFocusSettings) {
  if (!fs::exists(kSet + "/left01.jpg")) GTEST_SKIP() << kSet << " is absent";
  const std::string out = path("endoscope.yaml");
  CliRun r = calibrate({"--left", kSet + "/left*.jpg", "--right", kSet + "/right*.jpg", "--board", "9x6", "--square", "30",
                     "--focus", "2", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(json_number(r.out, "pairs_found"), 13);
  EXPECT_EQ(json_number(r.out, "pairs_used"), 13);
  EXPECT_NEAR(json_number(r.out, "baseline"), 100.0, 1.0);
  EXPECT_NEAR(json_number(r.out, "fx"), 533.1, 5.3);
  EXPECT_LT(json_number(r.out, "rms_stereo"), 0.3);
  EXPECT_LT(json_number(r.out, "epipolar_rms_px"), 0.3);
  EXPECT_NE(r.out.find("\"image_size\": [640, 480]"), std::string::npos) << r.out;
  // A second focus setting goes into the same file; --focus picks it back.
  CliRun r2 = calibrate({"--left", kSet + "/left*.jpg", "--right", kSet + "/right*.jpg", "--board", "9x6", "--square", "30",
                      "--focus", "5", "--out", out});
  ASSERT_EQ(r2.code, 0) << r2.err;
  auto focus = tracking::list_focus_settings(out);
  ASSERT_TRUE(focus.ok()) << focus.error();
  EXPECT_EQ(focus->size(), 2u);
  auto c = tracking::load_calibration(out, 5);
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_NEAR(c->baseline(), 100.0, 1.0);
  EXPECT_EQ(c->board->cols, 9);
}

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
  if (fs::exists(kSet + "/left01.jpg")) {
    expect_usage_error({"--left", kSet + "/left0*.jpg", "--right", kSet + "/right*.jpg", "--square", "30", "--board",
                        "9x6", "--out", path("o.yaml")},
                       "matches 9 files but");
  }
  EXPECT_FALSE(fs::exists(path("o.yaml")));
}

TEST_F(CalibrateCli, TooFewViewsIsARuntimeFailureAndWritesNothing) {
  if (!fs::exists(kSet + "/left01.jpg")) GTEST_SKIP() << kSet << " is absent";
  CliRun r = calibrate({"--left", kSet + "/left0[1-3].jpg", "--right", kSet + "/right0[1-3].jpg", "--board", "9x6",
                     "--square", "30", "--out", path("few.yaml")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("only 3 usable pairs of 3"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("few.yaml")));
}

TEST_F(CalibrateCli, ImportsTheSurgtCalibration) {
  const std::string file = std::string(PALPATION_SHARED_DATA_DIR) + "/surgt_invivo_stereo_clip/calibration.yaml";
  if (!fs::exists(file)) GTEST_SKIP() << file << " is absent";
  CliRun r = calibrate({"--opencv-intrinsics", file, "--image-size", "1280x1024", "--out", path("surgt.yaml")});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NEAR(json_number(r.out, "baseline"), 4.1435, 1e-3);
  EXPECT_NEAR(json_number(r.out, "f_rectified_px"), 1120.226, 0.01);
  EXPECT_NE(r.out.find("\"rms_stereo\": null"), std::string::npos);  // unknown for an import, not 0
  EXPECT_TRUE(tracking::load_calibration(path("surgt.yaml")).ok());
}

}  // namespace
}  // namespace palpation::cli
