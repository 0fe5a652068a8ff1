// The simulated rig's calibration file (data/calib/sim_rig.yaml) loads through the tracking
// library and rectifies the rig's images with sub-0.1 px row error.
#include <hal/sim/sim_rig.h>
#include <tracking/calibration_io.h>
#include <tracking/rectifier.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include <algorithm>
#include <filesystem>
#include <iostream>

namespace palpation {
namespace {

const std::string kFile = std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml";

TEST(SimRigCalibration, LoadsAndMatchesTheRigModel) {
  ASSERT_TRUE(std::filesystem::exists(kFile)) << kFile << " is part of the repository and must exist";
  auto calib = tracking::load_calibration(kFile);
  ASSERT_TRUE(calib.ok()) << calib.error();
  auto rig = hal::sim::SimRig::create({});
  ASSERT_TRUE(rig.ok()) << rig.error();
  const auto& m = (*rig)->model();
  EXPECT_EQ(calib->image_size, cv::Size(m.width, m.height));
  EXPECT_LT(cv::norm(calib->P1, m.P1(), cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(calib->P2, m.P2(), cv::NORM_INF), 1e-9);
  EXPECT_LT(cv::norm(calib->Q, m.Q(), cv::NORM_INF), 1e-9);
  EXPECT_NEAR(calib->baseline(), m.baseline_mm, 1e-9);
  // The wrong camera size is refused, not silently used.
  EXPECT_FALSE(tracking::StereoRectifier::create(*calib, {1280, 1024}).ok());
}

TEST(SimRigCalibration, RectifiedSimImagesLineUpRowsToATenthOfAPixel) {
  ASSERT_TRUE(std::filesystem::exists(kFile)) << kFile << " is part of the repository and must exist";
  auto calib = tracking::load_calibration(kFile);
  ASSERT_TRUE(calib.ok()) << calib.error();
  hal::sim::SimRigOptions opt;
  opt.image_noise_sigma = 0.0;  // measure geometry, not pixel noise
  auto rig = hal::sim::SimRig::create(opt);
  ASSERT_TRUE(rig.ok()) << rig.error();
  const auto& m = (*rig)->model();
  auto rect = tracking::StereoRectifier::create(*calib, {m.width, m.height});
  ASSERT_TRUE(rect.ok()) << rect.error();
  cv::Mat l, r, rl, rr;
  (*rig)->render(0, l, r);
  ASSERT_TRUE(rect->rectify(l, r, rl, rr).ok());
  // The rig renders rectified, distortion-free images: the maps must be the identity.
  cv::Mat diff;
  cv::absdiff(l, rl, diff);
  EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
  // Ground truth: the tool's true projections must stay put through the point rectification.
  const auto truth = (*rig)->tool_truth(0.0);
  const auto tl = rect->rectify_points(0, {cv::Point2f(truth.left_px)});
  const auto tr = rect->rectify_points(1, {cv::Point2f(truth.right_px)});
  EXPECT_NEAR(tl[0].y - tr[0].y, 0.0, 0.01);
  // Image features: corners in the left image tracked into the right with LK (free in 2-D).
  cv::Mat gl, gr;
  cv::cvtColor(rl, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(rr, gr, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> pl, pr, back;
  cv::goodFeaturesToTrack(gl, pl, 400, 0.01, 8);
  ASSERT_GT(pl.size(), 50u);
  for (const auto& p : pl) pr.emplace_back(p.x - static_cast<float>(truth.disparity_px), p.y);
  back = pl;
  std::vector<uchar> ok, ok2;
  std::vector<float> err;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 0.001);
  cv::calcOpticalFlowPyrLK(gl, gr, pl, pr, ok, err, cv::Size(21, 21), 3, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
  cv::calcOpticalFlowPyrLK(gr, gl, pr, back, ok2, err, cv::Size(21, 21), 3, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<double> dy;
  for (std::size_t i = 0; i < pl.size(); ++i)
    if (ok[i] && ok2[i] && cv::norm(back[i] - pl[i]) < 0.1 && pr[i].x > 10 && pr[i].x < m.width - 10)
      dy.push_back(std::abs(pl[i].y - pr[i].y));
  ASSERT_GT(dy.size(), 30u);
  std::sort(dy.begin(), dy.end());
  const double median = dy[dy.size() / 2], p95 = dy[dy.size() * 95 / 100];
  RecordProperty("median_dy_px", std::to_string(median));
  std::cout << "sim rig rectified features |dy|: median " << median << " p95 " << p95 << " over " << dy.size() << "\n";
  EXPECT_LT(median, 0.1) << "p95 " << p95 << " over " << dy.size();
  // The tail is LK on a tilted plane (the two eyes see it foreshortened differently), not rows.
  EXPECT_LT(p95, 0.5);
}

}  // namespace
}  // namespace palpation
