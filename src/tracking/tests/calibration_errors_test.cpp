// Bad input to the calibration: clear one-line errors, no crash, no identity fallback.
#include "calibration_render.h"

#include <tracking/calibration.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace palpation::tracking {
namespace {

void expect_failure(const Result<CalibrationOutcome>& r, const std::string& needle) {
  ASSERT_FALSE(r.ok()) << "expected an error containing '" << needle << "'";
  EXPECT_NE(r.error().find(needle), std::string::npos) << r.error();
  EXPECT_EQ(r.error().find('\n'), std::string::npos) << r.error();
}

std::vector<StereoImagePair> blank_pairs(int n, cv::Size size = {320, 240}) {
  std::vector<StereoImagePair> v;
  cv::RNG rng(7);
  for (int i = 0; i < n; ++i) {
    StereoImagePair p;
    p.name = "blank" + std::to_string(i);
    p.left = cv::Mat(size, CV_8U);
    p.right = cv::Mat(size, CV_8U);
    // Some structure (blobs on a gradient), but no chessboard.
    for (cv::Mat* m : {&p.left, &p.right}) {
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) m->at<uchar>(y, x) = static_cast<uchar>((x + y) * 200 / (size.width + size.height));
      for (int k = 0; k < 12; ++k)
        cv::circle(*m, {rng.uniform(0, size.width), rng.uniform(0, size.height)}, rng.uniform(5, 30),
                   cv::Scalar(rng.uniform(0, 255)), cv::FILLED);
    }
    v.push_back(p);
  }
  return v;
}

TEST(CalibrationErrors, NoBoardInAnyPair) {
  CalibrationOptions opt;
  expect_failure(calibrate_stereo(blank_pairs(3), opt), "no usable board in any of the 3 pairs");
}

TEST(CalibrationErrors, NoPairsAtAll) { expect_failure(calibrate_stereo({}, CalibrationOptions{}), "no image pairs"); }

TEST(CalibrationErrors, FewerThanTheMinimumViews) {
  testing::RigRenderer renderer({}, 2);
  ChessboardSpec board;
  board.square_size = 4.0;
  std::vector<StereoImagePair> pairs;
  const auto views = testing::standard_views();
  for (int i = 0; i < 3; ++i) pairs.push_back(renderer.render(board, views[i].first, views[i].second, 0.0, 0));
  auto blanks = blank_pairs(1, renderer.rig.size);
  pairs.push_back(blanks[0]);  // one pair without a board
  CalibrationOptions opt;
  opt.board = board;
  opt.min_pairs = 5;
  auto r = calibrate_stereo(pairs, opt);
  expect_failure(r, "only 3 usable pairs of 4, need at least 5");
  expect_failure(r, "1 no board in either image");
  // Wrong board size given: the 7x5 board is not found as 8x5.
  opt.board.cols = 8;
  opt.min_pairs = 1;
  expect_failure(calibrate_stereo({pairs[0]}, opt), "no usable board");
}

TEST(CalibrationErrors, MismatchedImageSizes) {
  auto pairs = blank_pairs(2);
  pairs[1].right = cv::Mat(200, 320, CV_8U, cv::Scalar(0));
  expect_failure(calibrate_stereo(pairs, CalibrationOptions{}), "blank1: left image is 320x240 but right is 320x200");
  pairs = blank_pairs(2);
  pairs.push_back(blank_pairs(1, {640, 480})[0]);
  pairs.back().name = "big";
  expect_failure(calibrate_stereo(pairs, CalibrationOptions{}), "big: image size 640x480 differs");
  pairs = blank_pairs(1);
  pairs[0].left = cv::Mat();
  expect_failure(calibrate_stereo(pairs, CalibrationOptions{}), "empty image");
}

TEST(CalibrationErrors, InvalidBoards) {
  EXPECT_FALSE(parse_board_size("7").ok());
  EXPECT_FALSE(parse_board_size("7x").ok());
  EXPECT_FALSE(parse_board_size("-7x5").ok());
  EXPECT_FALSE(parse_board_size("2x5").ok());
  auto sq = parse_board_size("6x6");
  ASSERT_FALSE(sq.ok());
  EXPECT_NE(sq.error().find("square"), std::string::npos);
  auto ok = parse_board_size("9x6");
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->cols, 9);
  EXPECT_EQ(ok->rows, 6);
  CalibrationOptions opt;
  opt.board.square_size = 0;
  expect_failure(calibrate_stereo(blank_pairs(1), opt), "square size");
}

TEST(CalibrationErrors, DetectionOnEmptyOrFlatImagesIsNotFound) {
  ChessboardSpec b;
  EXPECT_EQ(detect_chessboard(cv::Mat(), b).status, DetectionStatus::not_found);
  EXPECT_EQ(detect_chessboard(cv::Mat(240, 320, CV_8U, cv::Scalar(128)), b).status, DetectionStatus::not_found);
  EXPECT_TRUE(std::isnan(detect_chessboard(cv::Mat(240, 320, CV_8U, cv::Scalar(128)), b).edge_width_px));
}

TEST(CalibrationErrors, RectificationNeedsTheParameters) {
  StereoCalibration c;
  auto st = compute_rectification(c);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().find("K1, K2, R, T"), std::string::npos);
  EpipolarError e = rectified_epipolar_error(c, {}, {});
  EXPECT_EQ(e.points, 0);
  EXPECT_TRUE(std::isnan(e.rms_px));  // unknown, not 0
}

}  // namespace
}  // namespace palpation::tracking
