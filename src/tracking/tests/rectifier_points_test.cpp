// raw_points is the inverse of rectify_points (rectified pixel <-> raw pixel), on a rig with
// lens distortion and a rectifying rotation, so overlays and clicks on raw views land where the
// tracker (which works on rectified images) means.
#include <tracking/rectifier.h>

#include <opencv2/calib3d.hpp>

#include <gtest/gtest.h>

namespace palpation::tracking {
namespace {

StereoCalibration distorted_rig() {
  StereoCalibration c;
  c.image_size = cv::Size(640, 480);
  c.K1 = (cv::Mat_<double>(3, 3) << 690, 0, 315, 0, 695, 245, 0, 0, 1);
  c.K2 = (cv::Mat_<double>(3, 3) << 705, 0, 330, 0, 700, 236, 0, 0, 1);
  c.D1 = (cv::Mat_<double>(1, 5) << -0.21, 0.05, 0.001, -0.0005, 0.0);
  c.D2 = (cv::Mat_<double>(1, 5) << -0.18, 0.03, -0.001, 0.0007, 0.0);
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << 0.01, -0.03, 0.005);
  cv::Rodrigues(rvec, c.R);
  c.T = (cv::Mat_<double>(3, 1) << -5.0, 0.1, 0.05);
  cv::stereoRectify(c.K1, c.D1, c.K2, c.D2, c.image_size, c.R, c.T, c.R1, c.R2, c.P1, c.P2, c.Q,
                    cv::CALIB_ZERO_DISPARITY, 0);
  return c;
}

TEST(StereoRectifierPoints, RawPointsInvertRectifyPointsOnADistortedRig) {
  auto r = StereoRectifier::create(distorted_rig(), cv::Size(640, 480));
  ASSERT_TRUE(r.ok()) << r.error();
  std::vector<cv::Point2f> raw;
  for (float y = 40; y < 460; y += 60)
    for (float x = 40; x < 620; x += 70) raw.emplace_back(x, y);
  for (int side = 0; side < 2; ++side) {
    const auto rect = r->rectify_points(side, raw);
    const auto back = r->raw_points(side, rect);
    ASSERT_EQ(back.size(), raw.size());
    double worst = 0, moved = 0;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      worst = std::max(worst, cv::norm(back[i] - raw[i]));
      moved = std::max(moved, cv::norm(rect[i] - raw[i]));
    }
    EXPECT_LT(worst, 0.01) << "side " << side;
    EXPECT_GT(moved, 5.0) << "the rig must move points for this test to mean anything";
  }
}

}  // namespace
}  // namespace palpation::tracking
