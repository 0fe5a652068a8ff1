// Real data: OpenCV's stereo chessboard set (Bouguet's 9x6 board, 30 mm squares, 13 pairs).
// Reference figures are in ../shared/data/opencv_stereo_chessboard_9x6/README.md.
#include <tracking/calibration.h>
#include <tracking/calibration_images.h>
#include <tracking/rectifier.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>

namespace palpation::tracking {
namespace {

const std::string kDir = std::string(PALPATION_SHARED_DATA_DIR) + "/opencv_stereo_chessboard_9x6";

CalibrationOptions bouguet_options() {
  CalibrationOptions opt;
  opt.board.cols = 9;
  opt.board.rows = 6;
  opt.board.square_size = 30.0;  // mm, Bouguet's example page (see README)
  return opt;
}

class ChessboardSet : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kDir + "/left01.jpg")) GTEST_SKIP() << kDir << " is absent";
    auto paths = pair_image_globs(kDir + "/left*.jpg", kDir + "/right*.jpg");
    ASSERT_TRUE(paths.ok()) << paths.error();
    auto pairs = load_image_pairs(*paths);
    ASSERT_TRUE(pairs.ok()) << pairs.error();
    pairs_ = *pairs;
  }
  std::vector<StereoImagePair> pairs_;
};

TEST_F(ChessboardSet, ReproducesBouguetsReferenceCalibration) {
  auto r = calibrate_stereo(pairs_, bouguet_options());
  ASSERT_TRUE(r.ok()) << r.error();
  const auto& rep = r->report;
  const auto& c = r->calibration;
  std::cout << "rms L/R/stereo " << rep.rms_left_px << " " << rep.rms_right_px << " " << rep.rms_stereo_px
            << "  T " << c.T.t() << "  fx L/R " << rep.fx_left_px << " " << rep.fx_right_px << "  epipolar rms/max "
            << rep.epipolar.rms_px << " " << rep.epipolar.max_px << "\n";
  EXPECT_EQ(rep.pairs_found, 13);
  EXPECT_EQ(rep.pairs_used, 13);  // the board is found in all 26 images (README)
  // Bouguet: fc_left ~ 533.1, fc_right ~ 536.7 px (his own corner extractor, 14 pairs):
  // within 1 %, the spread between calibration tools on this set.
  EXPECT_NEAR(rep.fx_left_px, 533.1, 5.3);
  EXPECT_NEAR(rep.fy_left_px, 533.1, 5.3);
  EXPECT_NEAR(rep.fx_right_px, 536.7, 5.4);
  // T ~ [-99.85, 0.82, 0.44] mm +- [0.14, 0.12, 0.52] (1 sigma): within 3 sigma on each axis.
  EXPECT_NEAR(c.T.at<double>(0), -99.85, 3 * 0.14);
  EXPECT_NEAR(c.T.at<double>(1), 0.82, 3 * 0.12);
  EXPECT_NEAR(c.T.at<double>(2), 0.44, 3 * 0.52);
  EXPECT_NEAR(c.baseline(), 100.0, 1.0);  // README: 100 +- 1 mm from a correct implementation
  // Our 11x11 subpixel window gives 0.2 px (OpenCV's sample with 23x23 gets 0.45, see next test).
  EXPECT_LT(rep.rms_stereo_px, 0.3);
  EXPECT_LT(rep.epipolar.rms_px, 0.3);
  EXPECT_LT(rep.epipolar.max_px, 1.0);
}

TEST_F(ChessboardSet, ReproducesOpenCvsFiguresWithItsCornerWindow) {
  // The stereo_calib sample refines corners with cornerSubPix(winSize 11x11), a 23x23 window;
  // the README's "computed here" numbers use it: mono 0.408 / 0.458 px, stereo 0.447 px
  // (FIX_INTRINSIC), T = [-100.33, 1.25, 1.59] mm; refined intrinsics: 0.444 px, |T| = 100.14.
  CalibrationOptions opt = bouguet_options();
  opt.detection.subpixel_window_px = 23;
  auto r = calibrate_stereo(pairs_, opt);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_NEAR(r->report.rms_left_px, 0.408, 0.01);
  EXPECT_NEAR(r->report.rms_right_px, 0.458, 0.01);
  EXPECT_NEAR(r->report.rms_stereo_px, 0.447, 0.01);
  EXPECT_NEAR(r->calibration.T.at<double>(0), -100.33, 0.05);
  opt.refine_intrinsics_in_stereo = true;
  auto refined = calibrate_stereo(pairs_, opt);
  ASSERT_TRUE(refined.ok()) << refined.error();
  EXPECT_NEAR(refined->report.rms_stereo_px, 0.444, 0.01);
  EXPECT_NEAR(refined->calibration.baseline(), 100.14, 0.05);
  // The per-view errors single out the view the large window hurts (pair 02: > 1 px).
  double worst = 0;
  std::string worst_name;
  for (const auto& p : r->report.pairs)
    if (p.rms_stereo_px > worst) worst = p.rms_stereo_px, worst_name = p.name;
  EXPECT_EQ(worst_name, "left02.jpg");
  EXPECT_GT(worst, 1.0);
}

TEST_F(ChessboardSet, RectifiedImagesHaveTheBoardOnTheSameRows) {
  auto r = calibrate_stereo(pairs_, bouguet_options());
  ASSERT_TRUE(r.ok()) << r.error();
  auto rect = StereoRectifier::create(r->calibration, pairs_.front().left.size());
  ASSERT_TRUE(rect.ok()) << rect.error();
  // End to end through the remap tables: detect the board again in the rectified images.
  std::vector<double> dy;
  cv::Mat rl, rr;
  for (const auto& p : pairs_) {
    ASSERT_TRUE(rect->rectify(p.left, p.right, rl, rr).ok());
    auto d = detect_pair({p.name, rl, rr}, bouguet_options().board);
    if (d.left.status != DetectionStatus::found || d.right.status != DetectionStatus::found) continue;
    for (std::size_t i = 0; i < d.left.corners.size(); ++i) dy.push_back(std::abs(d.left.corners[i].y - d.right.corners[i].y));
  }
  ASSERT_GT(dy.size(), 10u * 54u);  // at least 10 of the 13 boards survive the alpha = 0 crop
  std::sort(dy.begin(), dy.end());
  const double median = dy[dy.size() / 2], p95 = dy[dy.size() * 95 / 100];
  std::cout << "rectified corner |dy|: median " << median << " p95 " << p95 << " max " << dy.back() << " over "
            << dy.size() << " corners\n";
  EXPECT_LT(median, 0.2);
  EXPECT_LT(p95, 0.6);
}

TEST_F(ChessboardSet, TooFewViewsAreRefusedWithTheCount) {
  std::vector<StereoImagePair> few(pairs_.begin(), pairs_.begin() + 3);
  auto r = calibrate_stereo(few, bouguet_options());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("only 3 usable pairs of 3, need at least 5"), std::string::npos) << r.error();
}

}  // namespace
}  // namespace palpation::tracking
