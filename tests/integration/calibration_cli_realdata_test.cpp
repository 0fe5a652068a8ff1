// `palpation calibrate` on real data in ../shared/data (label realdata; each test skips with a
// message when its folder is absent): the OpenCV chessboard set, focus merging, too few views,
// a glob count mismatch, and the SurgT calibration import.
#include "calibrate_cli.h"

#include <tracking/calibration_io.h>

#include <algorithm>

namespace palpation::cli {
namespace {

using namespace test;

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
  EXPECT_EQ(hal::json::parse(r.out).value().at("image_size"), hal::json::Value::array({640, 480})) << r.out;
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

TEST_F(CalibrateCli, MismatchedGlobCountsAreAOneLineUsageError) {
  if (!fs::exists(kSet + "/left01.jpg")) GTEST_SKIP() << kSet << " is absent";
  CliRun r = calibrate({"--left", kSet + "/left0*.jpg", "--right", kSet + "/right*.jpg", "--square", "30", "--board",
                        "9x6", "--out", path("o.yaml")});
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("matches 9 files but"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(r.out.empty());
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
