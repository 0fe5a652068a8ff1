// Synthetic round trip: render a 7x5 board through a known distorted stereo pair, calibrate,
// and compare with the truth; then rectify fresh renders and check that rows line up.
#include "calibration_render.h"

#include <tracking/calibration.h>
#include <tracking/rectifier.h>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <memory>

namespace palpation::tracking {
namespace {

using testing::RigRenderer;
using testing::standard_views;

ChessboardSpec thesis_board() {
  ChessboardSpec b;  // 7x5 inner corners (thesis), 4 mm squares
  b.square_size = 4.0;
  return b;
}

class SyntheticCalibration : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    renderer_ = std::make_unique<RigRenderer>(testing::SyntheticRig{}, 3);
    pairs_ = std::make_unique<std::vector<StereoImagePair>>();
    unsigned seed = 1;
    for (const auto& [rvec, centre] : standard_views()) {
      auto p = renderer_->render(thesis_board(), rvec, centre, 1.5, seed++);
      p.name = "view" + std::to_string(seed);
      pairs_->push_back(p);
    }
    CalibrationOptions opt;
    opt.board = thesis_board();
    detections_ = std::make_unique<std::vector<PairDetection>>();
    for (const auto& p : *pairs_) detections_->push_back(detect_pair(p, opt.board, opt.detection));
    auto r = calibrate_stereo(*pairs_, opt);  // the full pipeline from images
    ASSERT_TRUE(r.ok()) << r.error();
    outcome_ = std::make_unique<CalibrationOutcome>(*r);
  }
  static void TearDownTestSuite() {
    renderer_.reset();
    pairs_.reset();
    detections_.reset();
    outcome_.reset();
  }
  // Largest pixel displacement between the true and the estimated undistortion over the part
  // of the image the boards covered (a fitted polynomial says nothing outside its data):
  // compares K and D together (the individual coefficients trade against each other).
  static double undistortion_difference_px(const cv::Mat& K_true, const cv::Mat& D_true, const cv::Mat& K_est,
                                           const cv::Mat& D_est, const cv::Mat& coverage) {
    std::vector<cv::Point2f> grid;
    for (int y = 10; y < coverage.rows; y += 20)
      for (int x = 10; x < coverage.cols; x += 20)
        if (coverage.at<cv::Vec3b>(y, x)[0] < 255) grid.emplace_back(static_cast<float>(x), static_cast<float>(y));
    EXPECT_GT(grid.size(), 200u);
    std::vector<cv::Point2f> a, b;
    cv::undistortPoints(grid, a, K_true, D_true, cv::noArray(), K_true);
    cv::undistortPoints(grid, b, K_est, D_est, cv::noArray(), K_true);
    double worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, static_cast<double>(cv::norm(a[i] - b[i])));
    return worst;
  }

  static std::unique_ptr<RigRenderer> renderer_;
  static std::unique_ptr<std::vector<StereoImagePair>> pairs_;
  static std::unique_ptr<std::vector<PairDetection>> detections_;  // reused to keep the tests fast
  static std::unique_ptr<CalibrationOutcome> outcome_;
};
std::unique_ptr<RigRenderer> SyntheticCalibration::renderer_;
std::unique_ptr<std::vector<StereoImagePair>> SyntheticCalibration::pairs_;
std::unique_ptr<std::vector<PairDetection>> SyntheticCalibration::detections_;
std::unique_ptr<CalibrationOutcome> SyntheticCalibration::outcome_;





TEST_F(SyntheticCalibration, RoundTripRecoversTheRig) {
  ASSERT_TRUE(outcome_);
  // One test for the read-only checks: ctest runs every test in its own process, which
  // renders and calibrates again.
  {
    SCOPED_TRACE("uses every view and fits tightly");
    const auto& rep = outcome_->report;
    EXPECT_EQ(rep.pairs_found, 12);
    EXPECT_EQ(rep.pairs_used, 12);
    // Rendered corners with 1.5 grey-level noise: subpixel corners are good to ~0.05 px.
    EXPECT_LT(rep.rms_left_px, 0.1);
    EXPECT_LT(rep.rms_right_px, 0.1);
    EXPECT_LT(rep.rms_stereo_px, 0.1);
    ASSERT_EQ(rep.pairs.size(), 12u);
    for (const auto& p : rep.pairs) {
      EXPECT_EQ(p.verdict, PairVerdict::used) << p.name;
      EXPECT_LT(p.rms_stereo_px, 0.15) << p.name;
    }
  }
  {
    SCOPED_TRACE("recovers the intrinsics, non-square pixels kept");
    const auto& c = outcome_->calibration;
    const auto& rig = renderer_->rig;
    for (int k = 0; k < 2; ++k) {
      const cv::Mat& Kt = k == 0 ? rig.K1 : rig.K2;
      const cv::Mat& Ke = k == 0 ? c.K1 : c.K2;
      // 0.5 % of f is ~2.6 px: what twelve views of a small board pin down (Zhang's method).
      EXPECT_NEAR(Ke.at<double>(0, 0), Kt.at<double>(0, 0), 0.005 * Kt.at<double>(0, 0)) << "camera " << k;
      EXPECT_NEAR(Ke.at<double>(1, 1), Kt.at<double>(1, 1), 0.005 * Kt.at<double>(1, 1)) << "camera " << k;
      // fx != fy is kept, not averaged away: the aspect ratio is much better determined than f.
      EXPECT_NEAR(Ke.at<double>(0, 0) / Ke.at<double>(1, 1), Kt.at<double>(0, 0) / Kt.at<double>(1, 1), 0.001);
    }
    // Within 1 px over the covered area: includes the principal-point uncertainty (~1 px for
    // twelve views); the stereo geometry that depends on it is checked directly below.
    EXPECT_LT(undistortion_difference_px(rig.K1, rig.D1, c.K1, c.D1, outcome_->report.coverage_left), 1.0);
    EXPECT_LT(undistortion_difference_px(rig.K2, rig.D2, c.K2, c.D2, outcome_->report.coverage_right), 1.0);
  }
  {
    SCOPED_TRACE("recovers baseline and rotation");
    const auto& c = outcome_->calibration;
    const auto& rig = renderer_->rig;
    EXPECT_NEAR(c.baseline(), cv::norm(rig.T), 0.02 * cv::norm(rig.T));  // 2 % of 5 mm
    EXPECT_LT(c.T.at<double>(0), 0.0);                                    // right camera on the right
    cv::Mat dR = c.R * rig.R.t();
    cv::Vec3d rv;
    cv::Rodrigues(dR, rv);
    EXPECT_LT(cv::norm(rv), 0.003);  // < 0.2 degree
    EXPECT_EQ(outcome_->report.image_size, rig.size);
  }
  {
    SCOPED_TRACE("calibration corners lie on rows after rectification");
    EXPECT_LT(outcome_->report.epipolar.rms_px, 0.1);
    EXPECT_LT(outcome_->report.epipolar.max_px, 0.6);  // worst of ~840 noisy corners
    EXPECT_GT(outcome_->report.epipolar.points, 300);
  }
  {
    SCOPED_TRACE("coverage picture");
    const auto& rep = outcome_->report;
    ASSERT_EQ(rep.coverage_left.size(), renderer_->rig.size);
    EXPECT_EQ(rep.coverage_left.type(), CV_8UC3);
    EXPECT_GT(rep.coverage_left_fraction, 0.2);
    EXPECT_LT(rep.coverage_left_fraction, 1.0);  // boards never reached the image corners
    // A pixel at a board centre is shaded (covered), the extreme image corner is not.
    const cv::Vec3b far = rep.coverage_left.at<cv::Vec3b>(0, 0);
    EXPECT_EQ(far, cv::Vec3b(255, 255, 255));
  }
}

TEST_F(SyntheticCalibration, RectifiedFreshViewsLineUpToATenthOfAPixel) {
  ASSERT_TRUE(outcome_);
  auto rect = StereoRectifier::create(outcome_->calibration, renderer_->rig.size);
  ASSERT_TRUE(rect.ok()) << rect.error();
  // Views not used for the calibration, no noise: isolates the calibration + remap error.
  ChessboardSpec board = thesis_board();
  double sum = 0;
  int n = 0;
  double worst = 0;
  cv::Mat rl, rr;
  for (const auto& [rvec, centre] : {std::pair<cv::Vec3d, cv::Point3d>{{0.2, -0.2, 0.1}, {-2, 1, 50}},
                                     {{-0.25, 0.15, -0.2}, {3, -2, 53}}}) {
    auto p = renderer_->render(board, rvec, centre, 0.0, 0);
    ASSERT_TRUE(rect->rectify(p.left, p.right, rl, rr).ok());
    auto dl = detect_chessboard(rl, board);
    auto dr = detect_chessboard(rr, board);
    ASSERT_EQ(dl.status, DetectionStatus::found);
    ASSERT_EQ(dr.status, DetectionStatus::found);
    if ((dl.corners.back() - dl.corners.front()).dot(dr.corners.back() - dr.corners.front()) < 0)
      std::reverse(dr.corners.begin(), dr.corners.end());
    for (std::size_t i = 0; i < dl.corners.size(); ++i) {
      const double dy = std::abs(dl.corners[i].y - dr.corners[i].y);
      sum += dy;
      worst = std::max(worst, dy);
      ++n;
      EXPECT_GT(dl.corners[i].x, dr.corners[i].x);  // positive disparity in front of the rig
    }
  }
  EXPECT_LT(sum / n, 0.1);
  EXPECT_LT(worst, 0.3);
}

TEST_F(SyntheticCalibration, OptInSquarePixelsAndBlurRejection) {
  ASSERT_TRUE(outcome_);
  {
    SCOPED_TRACE("forcing fx = fy is opt-in and worse");
    CalibrationOptions opt;
    opt.board = thesis_board();
    opt.fix_aspect_ratio = true;
    auto r = calibrate_stereo_from_detections(*detections_, opt);
    ASSERT_TRUE(r.ok()) << r.error();
    EXPECT_DOUBLE_EQ(r->calibration.K1.at<double>(0, 0), r->calibration.K1.at<double>(1, 1));
    // The true fx/fy = 1.019 cannot be fitted with fx = fy: the reprojection error grows.
    EXPECT_GT(r->report.rms_left_px, 2 * outcome_->report.rms_left_px);
  }
  {
    SCOPED_TRACE("a blurred pair is rejected, the rest calibrate");
    StereoImagePair blurred = (*pairs_)[2];
    blurred.right = blurred.right.clone();
    cv::GaussianBlur(blurred.right, blurred.right, cv::Size(0, 0), 3.0);
    CalibrationOptions opt;
    opt.board = thesis_board();
    std::vector<PairDetection> detections = *detections_;
    detections[2] = detect_pair(blurred, opt.board, opt.detection);
    auto r = calibrate_stereo_from_detections(detections, opt);
    ASSERT_TRUE(r.ok()) << r.error();
    EXPECT_EQ(r->report.pairs_used, 11);
    EXPECT_EQ(r->report.pairs[2].verdict, PairVerdict::blurred_right);
    EXPECT_GT(r->report.pairs[2].edge_width_right_px, opt.detection.max_edge_width_px);
    EXPECT_LT(r->report.pairs[3].edge_width_right_px, opt.detection.max_edge_width_px);
  }
}



}  // namespace
}  // namespace palpation::tracking
