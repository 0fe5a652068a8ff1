// The tracker's steps and the whole tracker on real images (../shared/data):
//  - Middlebury 2003 Cones (GT disparity): templates cut from the left image matched into the
//    right along rows, disparity error against the ground truth;
//  - SurgT in-vivo stereo clip (no GT): forward-backward consistency over the clip, and no
//    'ok' on textureless (black border) or specular areas;
//  - laparoscopic mono clip (no GT): the same on real tissue motion, with a synthetic right view.
#include "tracking/gradient_ncc.h"
#include "tracking/phase_correlation.h"
#include "tracking/tool_tip_tracker.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace palpation::tracking {
namespace {

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

double rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? std::nan("") : std::sqrt(s / v.size());
}

// Issue 10: clicks 17-50 px from the image borders (where a 64 px template did not fit) start,
// with the disparity of the ground truth. Full grids and the other pairs: bench_initial_match.
TEST(MiddleburyCones, ClicksNearTheBordersStart) {
  PALPATION_REQUIRE_IMAGE(left, "middlebury2003_cones/im2.png");
  PALPATION_REQUIRE_IMAGE(right, "middlebury2003_cones/im6.png");
  PALPATION_REQUIRE_IMAGE(gt8, "middlebury2003_cones/disp2.png");
  PALPATION_REQUIRE_IMAGE(gt8r, "middlebury2003_cones/disp6.png");
  RectifiedGeometry g;
  g.focal_px = 700.0;
  g.cx = g.cx_right = (left.cols - 1) / 2.0;
  g.cy = (left.rows - 1) / 2.0;
  g.baseline = 5.0;
  int clicks = 0, started = 0;
  std::vector<double> err;
  for (int y = 20; y < left.rows - 20; y += 15)
    for (int x = 20; x < left.cols - 20; x += 15) {
      const int edge = std::min({x, y, left.cols - 1 - x, left.rows - 1 - y});
      if (edge < 17 || edge > 50) continue;
      const double d = gt8.at<uchar>(y, x) / 4.0;
      const int xr = cvRound(x - d);
      if (!(d > 0) || xr < 0 || std::abs(gt8r.at<uchar>(y, xr) / 4.0 - d) > 1.0) continue;  // occluded or unknown
      ++clicks;
      ToolTipTracker tracker;
      auto r = tracker.initialize(left, right, cv::Point2d(x, y), g);
      if (!r.ok()) continue;
      ++started;
      err.push_back(std::abs(r->disparity_px - d));
    }
  const double med = median(err);
  std::printf("Cones, clicks 17-50 px from a border: %d of %d started, median |err| %.3f px\n", started, clicks, med);
  ASSERT_GT(clicks, 100);
  EXPECT_GE(started, 0.75 * clicks);  // bench: 80-86 %
  EXPECT_LT(med, 0.3);                // bench: 0.21-0.23 px
}

TEST(MiddleburyCones, TemplateDisparityAgainstGroundTruth) {
  PALPATION_REQUIRE_IMAGE(left, "middlebury2003_cones/im2.png");
  PALPATION_REQUIRE_IMAGE(right, "middlebury2003_cones/im6.png");
  PALPATION_REQUIRE_IMAGE(gt8, "middlebury2003_cones/disp2.png");
  const GradientOptions gopt;  // the tracker's defaults
  const int n = 32;  // Cones is full of depth edges: a small template stays on one surface
  GradientMagnitude g(gopt);
  cv::Mat gl, gr, surface;
  g.compute(left, gl);
  g.compute(right, gr);
  PhaseCorrelator pc(cv::Size(n, n));
  std::vector<double> err_ncc, err_pc, err_fused;
  int patches = 0;
  for (int cy = n; cy < left.rows - n; cy += 6) {
    for (int cx = 64 + n; cx < left.cols - n; cx += 6) {
      const cv::Rect t(cx - n / 2, cy - n / 2, n, n);
      // Textured, unoccluded, one surface: all GT known and within 1 px over the template.
      double dmin, dmax;
      cv::minMaxLoc(gt8(t), &dmin, &dmax);
      if (dmin == 0 || (dmax - dmin) / 4.0 > 1.0) continue;
      if (mean_gradient(gl(t)) < 10.0) continue;
      // The template's centre is (cx - 0.5, cy - 0.5) for an even template: the mean of the 2x2
      // centre pixels' ground truth, not the one at (cx, cy).
      const double d_centre =
          (gt8.at<uchar>(cy - 1, cx - 1) + gt8.at<uchar>(cy - 1, cx) + gt8.at<uchar>(cy, cx - 1) + gt8.at<uchar>(cy, cx)) /
          16.0;
      // Along the row, the whole plausible range (0..64 px).
      const cv::Rect w = cv::Rect(t.x - 64, t.y - 1, n + 64 + 1, n + 2) & cv::Rect(0, 0, left.cols, left.rows);
      const NccMatch m = match_ncc(gr(w), gl(t), surface);
      if (!m.found || m.score < 0.8) continue;
      ++patches;
      const double d = t.x - (w.x + m.position.x);
      err_ncc.push_back(d - d_centre);
      // Apparent disparity by phase correlation at the integer NCC match.
      const cv::Rect tr(w.x + m.peak.x, t.y, n, n);
      const PhaseShift ps = pc.correlate(left(t), right(tr));
      err_pc.push_back((t.x - tr.x) - ps.shift.x - d_centre);
      err_fused.push_back(0.5 * (err_ncc.back() + err_pc.back()));  // equal weights, as the Kalman fusion
    }
  }
  std::vector<double> abs_ncc, abs_pc, abs_fused;
  for (double e : err_ncc) abs_ncc.push_back(std::abs(e));
  for (double e : err_pc) abs_pc.push_back(std::abs(e));
  for (double e : err_fused) abs_fused.push_back(std::abs(e));
  const auto frac_below = [](const std::vector<double>& v, double th) {
    return static_cast<double>(std::count_if(v.begin(), v.end(), [&](double x) { return x < th; })) / v.size();
  };
  double mean_signed = 0;
  for (double e : err_ncc) mean_signed += e / err_ncc.size();
  std::printf("Cones: gradient NCC signed mean error %.3f px\n", mean_signed);
  std::printf("Cones, %d textured one-surface %dx%d patches: gradient NCC + quadratic fit |err| median %.3f px, "
              "RMS %.3f px, < 0.25 px: %.1f %%; phase correlation median %.3f px, RMS %.3f px, < 0.25 px: %.1f %%\n",
              patches, n, n, median(abs_ncc), rms(err_ncc), 100 * frac_below(abs_ncc, 0.25), median(abs_pc), rms(err_pc),
              100 * frac_below(abs_pc, 0.25));
  std::printf("Cones: fused (mean of both) |err| median %.3f px, RMS %.3f px, < 0.25 px: %.1f %%\n", median(abs_fused),
              rms(err_fused), 100 * frac_below(abs_fused, 0.25));
  ASSERT_GT(patches, 100);
  EXPECT_LT(median(abs_ncc), 0.2);
  EXPECT_GT(frac_below(abs_ncc, 0.25), 0.75);
  EXPECT_LT(median(abs_pc), 0.15);
  EXPECT_GT(frac_below(abs_pc, 0.25), 0.9);
  EXPECT_LT(median(abs_fused), 0.15);
}

// SurgT: raw side-by-side clip, rectified here with the clip's calibration.
struct SurgtClip {
  std::vector<cv::Mat> left, right;  // rectified grey
  RectifiedGeometry geometry;
};

bool load_surgt(SurgtClip& clip) {
  cv::FileStorage fs(test::shared_data("surgt_invivo_stereo_clip/calibration.yaml"), cv::FileStorage::READ);
  if (!fs.isOpened()) return false;
  cv::Mat m1, d1, m2, d2, r, t;
  fs["M1"] >> m1;
  fs["D1"] >> d1;
  fs["M2"] >> m2;
  fs["D2"] >> d2;
  fs["R"] >> r;
  fs["T"] >> t;
  for (cv::Mat* mat : {&m1, &d1, &m2, &d2, &r, &t}) mat->convertTo(*mat, CV_64F);
  t = t.reshape(1, 3);
  const cv::Size size(1280, 1024);
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(m1, d1, m2, d2, size, r, t, r1, r2, p1, p2, q, cv::CALIB_ZERO_DISPARITY, 0);
  cv::Mat ml1, ml2, mr1, mr2;
  cv::initUndistortRectifyMap(m1, d1, r1, p1, size, CV_16SC2, ml1, ml2);
  cv::initUndistortRectifyMap(m2, d2, r2, p2, size, CV_16SC2, mr1, mr2);
  auto g = geometry_from_projections(p1, p2);
  if (!g.ok()) return false;
  clip.geometry = *g;
  cv::VideoCapture cap(test::shared_data("surgt_invivo_stereo_clip/video.mp4"));
  cv::Mat frame, grey, l, rr;
  while (cap.read(frame)) {
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    cv::remap(grey(cv::Rect(0, 0, 1280, 1024)), l, ml1, ml2, cv::INTER_LINEAR);
    cv::remap(grey(cv::Rect(1280, 0, 1280, 1024)), rr, mr1, mr2, cv::INTER_LINEAR);
    clip.left.push_back(l.clone());
    clip.right.push_back(rr.clone());
  }
  return clip.left.size() >= 5;
}

struct FbResult {
  int clicks = 0, initialised = 0, completed = 0, false_ok_flat = 0;
  std::vector<double> fb_px, disparity_px;
};

// Tracks each click forward over the sequence and back to frame 0 (a fresh tracker started
// where the forward run ended); the distance between the click and the backward end is the
// forward-backward error.
FbResult forward_backward(const std::vector<cv::Mat>& left, const std::vector<cv::Mat>& right,
                          const RectifiedGeometry& g, const std::vector<cv::Point2d>& clicks,
                          const ToolTipTrackerOptions& opt) {
  FbResult r;
  for (const auto& c : clicks) {
    ++r.clicks;
    ToolTipTracker fwd(opt);
    auto init = fwd.initialize(left[0], right[0], c, g);
    if (!init.ok()) continue;
    ++r.initialised;
    r.disparity_px.push_back(init->disparity_px);
    TrackSample s = *init;
    bool ok = true;
    for (size_t k = 1; k < left.size() && ok; ++k) {
      s = fwd.track(left[k], right[k], 0.04);
      ok = s.status == TrackStatus::ok;
      if (!ok && std::getenv("TRACK_VERBOSE")) std::printf("click %.0f,%.0f lost at %zu: %s\n", c.x, c.y, k, to_string(s.reason));
    }
    if (!ok) continue;
    ToolTipTracker back(opt);
    auto binit = back.initialize(left.back(), right.back(), s.left_px, g);
    if (!binit.ok()) continue;
    TrackSample b = *binit;
    for (size_t k = left.size() - 1; k-- > 0 && ok;) {
      b = back.track(left[k], right[k], 0.04);
      ok = b.status == TrackStatus::ok;
    }
    if (!ok) continue;
    ++r.completed;
    r.fb_px.push_back(std::hypot(b.left_px.x - c.x, b.left_px.y - c.y));
  }
  return r;
}

// Grid clicks on textured tissue (mean gradient well above the loss threshold).
std::vector<cv::Point2d> textured_clicks(const cv::Mat& grey, int step, int border, double min_gradient) {
  GradientMagnitude g;
  cv::Mat gm;
  g.compute(grey, gm);
  std::vector<cv::Point2d> out;
  for (int y = border; y < grey.rows - border; y += step)
    for (int x = border; x < grey.cols - border; x += step)
      if (mean_gradient(gm(cv::Rect(x - 32, y - 32, 64, 64))) > min_gradient) out.emplace_back(x, y);
  return out;
}

// Clicks whose template is flat (black border of the endoscope image) or mostly saturated.
std::vector<cv::Point2d> flat_or_specular_clicks(const cv::Mat& grey, int border) {
  std::vector<cv::Point2d> out;
  for (int y = border; y < grey.rows - border; y += 12)
    for (int x = border; x < grey.cols - border; x += 12) {
      const cv::Mat t = grey(cv::Rect(x - 32, y - 32, 64, 64));
      cv::Scalar mean, sd;
      cv::meanStdDev(t, mean, sd);
      const double saturated = cv::countNonZero(t >= 250) / 4096.0;
      if ((sd[0] < 3.0 && mean[0] < 30) || saturated > 0.3) out.emplace_back(x, y);
    }
  return out;
}

TEST(SurgtInVivo, ForwardBackwardConsistencyAndNoOkOnFlatAreas) {
  SurgtClip clip;
  if (!load_surgt(clip)) GTEST_SKIP() << "SurgT clip not found in " << PALPATION_SHARED_DATA_DIR;
  ToolTipTrackerOptions opt;
  opt.max_disparity_px = 200;
  auto clicks = textured_clicks(clip.left[0], 160, 200, 8.0);
  ASSERT_GT(clicks.size(), 5u);
  const FbResult fb = forward_backward(clip.left, clip.right, clip.geometry, clicks, opt);
  std::printf("SurgT in-vivo (%zu frames, 1280x1024 rectified): %d clicks, %d initialised, %d tracked forward and back; "
              "forward-backward error median %.3f px, RMS %.3f px; initial disparity median %.1f px (depth %.1f mm)\n",
              clip.left.size(), fb.clicks, fb.initialised, fb.completed, median(fb.fb_px), rms(fb.fb_px),
              median(fb.disparity_px), clip.geometry.focal_px * clip.geometry.baseline / median(fb.disparity_px));
  EXPECT_GE(fb.completed, fb.initialised / 2);
  EXPECT_LT(median(fb.fb_px), 0.5);
  for (double d : fb.disparity_px) {
    EXPECT_GT(d, 30.0);   // README: SIFT disparities 35-150 px
    EXPECT_LT(d, 160.0);
  }
  // Flat or specular templates must never be reported as tracked.
  int refused = 0, flats = 0;
  for (const auto& c : flat_or_specular_clicks(clip.left[0], 33)) {
    ++flats;
    ToolTipTracker t(opt);
    auto init = t.initialize(clip.left[0], clip.right[0], c, clip.geometry);
    if (!init.ok()) {
      ++refused;
      continue;
    }
    ADD_FAILURE() << "flat/specular click " << c << " initialised";
  }
  std::printf("SurgT: %d flat or specular clicks, %d refused\n", flats, refused);
  EXPECT_EQ(refused, flats);
}

TEST(LaparoscopicMono, ForwardBackwardOnRealTissueMotion) {
  cv::VideoCapture cap(test::shared_data("laparoscopic_mono_clip_rvimlab/endo.mp4"));
  if (!cap.isOpened()) GTEST_SKIP() << "laparoscopic clip not found";
  // 25 frames (1 s) at half size; the right view is the left one shifted by 40 px (a known,
  // constant disparity), so the stereo tracker runs on real tissue motion.
  const double shift = 40.0;
  std::vector<cv::Mat> left, right;
  cv::Mat frame, grey, small;
  const cv::Matx23d m(1, 0, -shift, 0, 1, 0);
  for (int k = 0; k < 25 && cap.read(frame); ++k) {
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    cv::resize(grey, small, cv::Size(640, 360), 0, 0, cv::INTER_AREA);
    left.push_back(small.clone());
    cv::Mat r;
    cv::warpAffine(small, r, m, small.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    right.push_back(r);
  }
  ASSERT_GE(left.size(), 25u);
  RectifiedGeometry g;
  g.focal_px = 500;
  g.cx = g.cx_right = 319.5;
  g.cy = 179.5;
  g.baseline = 5;
  ToolTipTrackerOptions opt;
  opt.max_disparity_px = 80;
  // Hand-held endoscope and breathing tissue move faster than a tool tip on a robot arm.
  opt.search_margin_px = 32;
  opt.max_jump_px = 16;
  auto clicks = textured_clicks(left[0], 48, 100, 6.0);
  ASSERT_GT(clicks.size(), 3u);
  const FbResult fb = forward_backward(left, right, g, clicks, opt);
  std::printf("laparoscopic clip (%zu frames, 640x360): %d clicks, %d initialised, %d tracked forward and back; "
              "forward-backward error median %.3f px, RMS %.3f px\n",
              left.size(), fb.clicks, fb.initialised, fb.completed, median(fb.fb_px), rms(fb.fb_px));
  for (double d : fb.disparity_px) EXPECT_NEAR(d, shift, 0.25);
  EXPECT_GT(fb.completed, 0);
  if (!fb.fb_px.empty()) {
    EXPECT_LT(median(fb.fb_px), 1.0);
  }
  int refused = 0, flats = 0;
  for (const auto& c : flat_or_specular_clicks(left[0], 33)) {
    ++flats;
    ToolTipTracker t(opt);
    if (!t.initialize(left[0], right[0], c, g).ok()) ++refused;
  }
  std::printf("laparoscopic clip: %d flat or specular clicks, %d refused\n", flats, refused);
  EXPECT_EQ(refused, flats);
}

}  // namespace
}  // namespace palpation::tracking
