// Real data: an in-vivo stereo endoscope clip (SurgT labelling sample) with its calibration.
// Imports the OpenCV-style calibration, checks the rectification against the published
// rectify.yaml, rectifies the raw video and measures the residual vertical disparity of
// matched features. Reference numbers: ../shared/data/surgt_invivo_stereo_clip/README.md.
#include <tracking/calibration_io.h>
#include <tracking/rectifier.h>

#include <gtest/gtest.h>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <filesystem>
#include <iostream>

namespace palpation::tracking {
namespace {

const std::string kDir = std::string(PALPATION_SHARED_DATA_DIR) + "/surgt_invivo_stereo_clip";

struct VerticalDisparity {
  int matches = 0;
  double median_px = 0, p95_px = 0, disparity_median_px = 0;
  double signed_median_px = 0;  // median of y_l - y_r: a systematic row offset
};

// ORB matches (Lowe ratio 0.75, mutual best) give pixel-level correspondences; pyramidal LK
// then refines each right position to subpixel in 2-D (it is free to move vertically, so
// it does not favour rows), and a backward LK pass must return within 0.3 px. Only gross
// outliers are cut (|dy| > 8 px or a disparity outside [min_d, 300] px), far wider than
// the error measured, so the cut does not shape the statistics.
VerticalDisparity measure_rows(const cv::Mat& left, const cv::Mat& right, double min_d = 0.0) {
  cv::Mat gl, gr;
  cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
  auto orb = cv::ORB::create(3000);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(gl, cv::noArray(), kl, dl);
  orb->detectAndCompute(gr, cv::noArray(), kr, dr);
  cv::BFMatcher bf(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> lr, rl;
  bf.knnMatch(dl, dr, lr, 2);
  bf.knnMatch(dr, dl, rl, 1);
  std::vector<cv::Point2f> pl, pr;
  for (const auto& m : lr) {
    if (m.size() < 2 || m[0].distance > 0.75f * m[1].distance) continue;
    const auto& back = rl[static_cast<std::size_t>(m[0].trainIdx)];
    if (back.empty() || back[0].trainIdx != m[0].queryIdx) continue;
    pl.push_back(kl[static_cast<std::size_t>(m[0].queryIdx)].pt);
    pr.push_back(kr[static_cast<std::size_t>(m[0].trainIdx)].pt);
  }
  VerticalDisparity v;
  if (pl.empty()) return v;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 0.001);
  std::vector<uchar> ok, ok_back;
  std::vector<float> err;
  std::vector<cv::Point2f> pr_refined = pr, pl_back = pl;
  cv::calcOpticalFlowPyrLK(gl, gr, pl, pr_refined, ok, err, cv::Size(21, 21), 1, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
  cv::calcOpticalFlowPyrLK(gr, gl, pr_refined, pl_back, ok_back, err, cv::Size(21, 21), 1, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<double> dy, disp, sdy;
  for (std::size_t i = 0; i < pl.size(); ++i) {
    if (!ok[i] || !ok_back[i] || cv::norm(pl_back[i] - pl[i]) > 0.3) continue;
    const double d = pl[i].x - pr_refined[i].x, y = std::abs(pl[i].y - pr_refined[i].y);
    if (y > 8 || d < min_d || d > 300) continue;
    dy.push_back(y);
    sdy.push_back(pl[i].y - pr_refined[i].y);
    disp.push_back(d);
  }
  v.matches = static_cast<int>(dy.size());
  if (dy.empty()) return v;
  std::sort(dy.begin(), dy.end());
  std::sort(disp.begin(), disp.end());
  std::sort(sdy.begin(), sdy.end());
  v.signed_median_px = sdy[sdy.size() / 2];
  v.median_px = dy[dy.size() / 2];
  v.p95_px = dy[dy.size() * 95 / 100];
  v.disparity_median_px = disp[disp.size() / 2];
  return v;
}

class SurgtClip : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(kDir + "/calibration.yaml")) GTEST_SKIP() << kDir << " is absent";
    auto c = import_opencv_stereo(kDir + "/calibration.yaml", kDir + "/calibration.yaml", {1280, 1024});
    ASSERT_TRUE(c.ok()) << c.error();
    calib_ = *c;
  }
  StereoCalibration calib_;
};

TEST_F(SurgtClip, ImportedCalibrationReproducesThePublishedRectification) {
  EXPECT_NEAR(calib_.baseline(), 4.1435, 1e-3);
  EXPECT_NEAR(calib_.rectified_focal_px(), 1120.226, 0.01);  // rectify.yaml f_pixels
  EXPECT_NEAR(calib_.P2.at<double>(0, 3), -4641.61, 0.05);
  EXPECT_NEAR(calib_.P1.at<double>(0, 2), 642.19, 0.01);
  EXPECT_NEAR(calib_.P1.at<double>(1, 2), 520.72, 0.01);
  EXPECT_NEAR(calib_.Q.at<double>(3, 2), 0.24134, 1e-4);
}

TEST_F(SurgtClip, RectifiedVideoFramesLineUpRows) {
  cv::VideoCapture cap(kDir + "/video.mp4");
  if (!cap.isOpened()) GTEST_SKIP() << "video.mp4 cannot be decoded here (no FFmpeg backend?)";
  cv::Mat frame;
  ASSERT_TRUE(cap.read(frame));
  ASSERT_EQ(frame.size(), cv::Size(2560, 1024));
  const cv::Mat left = frame(cv::Rect(0, 0, 1280, 1024)).clone(), right = frame(cv::Rect(1280, 0, 1280, 1024)).clone();
  auto rect = StereoRectifier::create(calib_, left.size());
  ASSERT_TRUE(rect.ok()) << rect.error();
  cv::Mat rl, rr;
  ASSERT_TRUE(rect->rectify(left, right, rl, rr).ok());
  const VerticalDisparity raw = measure_rows(left, right, -300.0), fixed = measure_rows(rl, rr);
  std::cout << "video frame 0: raw |dy| median " << raw.median_px << " p95 " << raw.p95_px << " signed " << raw.signed_median_px << " (" << raw.matches
            << " matches); rectified |dy| median " << fixed.median_px << " p95 " << fixed.p95_px << " signed " << fixed.signed_median_px << " ("
            << fixed.matches << " matches), disparity median " << fixed.disparity_median_px << " px\n";
  ASSERT_GT(fixed.matches, 200);
  // README (SIFT): median |dy| 0.44 px. We measure ~0.34 px, almost all of it a constant
  // row offset (signed median ~0.33 px) that the published rectified pairs show too: the
  // calibration file's own error, not the remap.
  EXPECT_LT(fixed.median_px, 0.6);
  EXPECT_LT(fixed.p95_px, 1.5);
  EXPECT_GT(fixed.disparity_median_px, 30.0);  // README: 35-150 px, median 73
  EXPECT_LT(fixed.disparity_median_px, 160.0);
}

TEST_F(SurgtClip, PublishedRectifiedPairsAreRowAligned) {
  const cv::Mat l = cv::imread(kDir + "/rectified_pairs/left_0001.png"), r = cv::imread(kDir + "/rectified_pairs/right_0001.png");
  ASSERT_FALSE(l.empty());
  ASSERT_FALSE(r.empty());
  const VerticalDisparity v = measure_rows(l, r);
  std::cout << "rectified_pairs/0001: |dy| median " << v.median_px << " p95 " << v.p95_px << " signed " << v.signed_median_px << " (" << v.matches
            << " matches), disparity median " << v.disparity_median_px << " px\n";
  ASSERT_GT(v.matches, 200);
  EXPECT_LT(v.median_px, 1.0);
  EXPECT_NEAR(v.disparity_median_px, 84.4, 5.0);  // README
}

}  // namespace
}  // namespace palpation::tracking
