// Stereo model of the simulated rig: projection, disparity, Q / P1 / P2 in OpenCV's conventions,
// and the committed calibration file.
#include <hal/sim/stereo_model.h>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <string>
#include <vector>

using palpation::hal::sim::StereoModel;

namespace {

cv::Point2d project_with(const cv::Mat& p, const cv::Point3d& x) {
  const cv::Mat h = p * (cv::Mat_<double>(4, 1) << x.x, x.y, x.z, 1.0);
  return {h.at<double>(0) / h.at<double>(2), h.at<double>(1) / h.at<double>(2)};
}

}  // namespace

TEST(SimGeometry, KnownPointProjectsWhereThePinholeModelSays) {
  const StereoModel m;
  const cv::Point3d p(3.0, -2.0, 50.0);
  const cv::Point2d l = m.project_left(p), r = m.project_right(p);
  EXPECT_DOUBLE_EQ(l.x, 700.0 * 3.0 / 50.0 + 319.5);
  EXPECT_DOUBLE_EQ(l.y, 700.0 * -2.0 / 50.0 + 239.5);
  EXPECT_DOUBLE_EQ(r.x, 700.0 * (3.0 - 5.0) / 50.0 + 319.5);
  EXPECT_DOUBLE_EQ(r.y, l.y);  // rectified: rows aligned
  // eq. 2.17: d = f b / z
  EXPECT_NEAR(l.x - r.x, 70.0, 1e-12);
  EXPECT_NEAR(m.disparity_px(50.0), 70.0, 1e-12);
}

TEST(SimGeometry, P1P2ProjectLikeTheModel) {
  const StereoModel m;
  EXPECT_DOUBLE_EQ(m.P2().at<double>(0, 3), -m.fx * m.baseline_mm);
  for (const cv::Point3d p : {cv::Point3d(0, 0, 40), cv::Point3d(-8, 5, 61), cv::Point3d(12, -9, 48)}) {
    const cv::Point2d l = project_with(m.P1(), p), r = project_with(m.P2(), p);
    EXPECT_NEAR(cv::norm(l - m.project_left(p)), 0.0, 1e-9);
    EXPECT_NEAR(cv::norm(r - m.project_right(p)), 0.0, 1e-9);
  }
}

TEST(SimGeometry, QReprojectsDisparityToThePoint) {
  const StereoModel m;
  EXPECT_DOUBLE_EQ(m.Q().at<double>(3, 2), 1.0 / m.baseline_mm);
  const std::vector<cv::Point3d> pts = {{0, 0, 40}, {-8, 5, 61}, {12, -9, 48}, {2.5, 1.0, 55}};
  for (const auto& p : pts) {
    const cv::Point2d l = m.project_left(p), r = m.project_right(p);
    // Through cv::perspectiveTransform (what reprojectImageTo3D does per pixel).
    std::vector<cv::Point3d> in = {{l.x, l.y, l.x - r.x}}, out;
    cv::perspectiveTransform(in, out, m.Q());
    EXPECT_NEAR(out[0].x, p.x, 1e-9);
    EXPECT_NEAR(out[0].y, p.y, 1e-9);
    EXPECT_NEAR(out[0].z, p.z, 1e-9);
    EXPECT_GT(out[0].z, 0.0);
    const cv::Point3d t = m.triangulate(l, l.x - r.x);
    EXPECT_NEAR(cv::norm(t - p), 0.0, 1e-9);
  }
  // And through reprojectImageTo3D on a disparity image.
  cv::Mat disp(3, 3, CV_32F, cv::Scalar(70.0f)), xyz;
  cv::reprojectImageTo3D(disp, xyz, m.Q());
  EXPECT_NEAR(xyz.at<cv::Vec3f>(1, 1)[2], 50.0f, 1e-4);
}

TEST(SimGeometry, MatchesOpenCvStereoRectifyOfTheSamePair) {
  const StereoModel m;
  const auto c = m.calibration();
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(c.K1, c.D1, c.K2, c.D2, cv::Size(m.width, m.height), c.R, c.T, r1, r2, p1, p2, q,
                    cv::CALIB_ZERO_DISPARITY, 0);
  EXPECT_LT(cv::norm(r1, c.R1, cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(r2, c.R2, cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(p1, c.P1, cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(p2, c.P2, cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(q, c.Q, cv::NORM_INF), 1e-6);
  // E and F: x_r^T F x_l = 0 for corresponding pixels.
  const cv::Point3d p(4, -3, 52);
  const cv::Point2d l = m.project_left(p), r = m.project_right(p);
  const cv::Mat xl = (cv::Mat_<double>(3, 1) << l.x, l.y, 1), xr = (cv::Mat_<double>(3, 1) << r.x, r.y, 1);
  EXPECT_NEAR(cv::Mat(xr.t() * c.F * xl).at<double>(0), 0.0, 1e-9);
  EXPECT_GT(cv::norm(c.F), 0.0);
}

TEST(SimGeometry, CommittedCalibrationFileEqualsTheModel) {
  const std::string path = std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml";
  cv::FileStorage fs(path, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened()) << path;
  const StereoModel m;
  const auto c = m.calibration();
  EXPECT_EQ(static_cast<int>(fs["image_width"]), m.width);
  EXPECT_EQ(static_cast<int>(fs["image_height"]), m.height);
  const std::vector<std::pair<const char*, cv::Mat>> keys = {
      {"K1", c.K1}, {"D1", c.D1}, {"K2", c.K2}, {"D2", c.D2}, {"R", c.R},   {"T", c.T},   {"E", c.E},
      {"F", c.F},   {"R1", c.R1}, {"R2", c.R2}, {"P1", c.P1}, {"P2", c.P2}, {"Q", c.Q}};
  for (const auto& [key, expected] : keys) {
    cv::Mat got;
    fs[key] >> got;
    ASSERT_FALSE(got.empty()) << key;
    ASSERT_EQ(got.size(), expected.size()) << key;
    EXPECT_LT(cv::norm(got, expected, cv::NORM_INF), 1e-12 * (1.0 + cv::norm(expected, cv::NORM_INF))) << key;
  }
  cv::Mat t;
  fs["T"] >> t;
  EXPECT_DOUBLE_EQ(t.at<double>(0), -m.baseline_mm);  // mm
}
