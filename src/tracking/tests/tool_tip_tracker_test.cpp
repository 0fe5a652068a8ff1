#include "tracking/tool_tip_tracker.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <random>

namespace palpation::tracking {
namespace {

// Synthetic rectified stereo pairs from real texture: a fronto-parallel textured plane
// carrying the tool point, scaled and rotated about that point, translated, at a known
// disparity, with Gaussian image noise. Truth is exact by construction.
struct Pose {
  cv::Point2d left_px;
  double disparity_px;
  double scale;
  double rotation_deg;
};

class SyntheticRig {
 public:
  SyntheticRig(const cv::Mat& texture, cv::Point2d texture_point, cv::Size size, double noise_sigma, unsigned seed)
      : texture_(texture), anchor_(texture_point), size_(size), noise_sigma_(noise_sigma), rng_(seed) {}

  void render(const Pose& p, cv::Mat& left, cv::Mat& right) {
    render_one(p, 0.0, left);
    render_one(p, -p.disparity_px, right);
  }

  // f = 700 px, b = 5 mm, principal point in the image centre.
  static RectifiedGeometry geometry(cv::Size size) {
    RectifiedGeometry g;
    g.focal_px = 700;
    g.cx = g.cx_right = (size.width - 1) / 2.0;
    g.cy = (size.height - 1) / 2.0;
    g.baseline = 5.0;
    g.width = size.width;
    g.height = size.height;
    return g;
  }

 private:
  void render_one(const Pose& p, double dx, cv::Mat& out) {
    cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(anchor_.x), static_cast<float>(anchor_.y)),
                                        p.rotation_deg, p.scale);
    m.at<double>(0, 2) += p.left_px.x + dx - anchor_.x;
    m.at<double>(1, 2) += p.left_px.y - anchor_.y;
    cv::warpAffine(texture_, warped_, m, size_, cv::INTER_CUBIC, cv::BORDER_REFLECT);
    noise_.create(size_, CV_32F);
    cv::randn(noise_, 0.0, noise_sigma_);
    warped_.convertTo(warped_f_, CV_32F);
    warped_f_ += noise_;
    warped_f_.convertTo(out, CV_8U);
  }
  cv::Mat texture_;
  cv::Point2d anchor_;
  cv::Size size_;
  double noise_sigma_;
  std::mt19937 rng_;
  cv::Mat warped_, warped_f_, noise_;
};

Pose pose_at(int k) {
  const double t = k / 30.0;
  Pose p;
  p.left_px = {160 + 25 * std::sin(2 * CV_PI * 0.3 * t), 120 + 15 * std::sin(2 * CV_PI * 0.21 * t)};
  p.disparity_px = 70 + 6 * std::sin(2 * CV_PI * 0.25 * t);  // depth 50 +- 4 mm
  p.scale = 1.0 + 0.22 * std::sin(2 * CV_PI * 0.17 * t);      // about 0.8 .. 1.22
  p.rotation_deg = 30.0 * std::sin(2 * CV_PI * 0.13 * t);
  return p;
}

TEST(ToolTipTracker, TracksScalingRotatingMovingTargetOnRealTexture) {
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 2.0, 3);
  const RectifiedGeometry g = SyntheticRig::geometry(size);
  ToolTipTracker tracker;
  cv::Mat l, r;
  Pose p0 = pose_at(0);
  p0.scale = 1.0;
  p0.rotation_deg = 0.0;
  rig.render(p0, l, r);
  auto init = tracker.initialize(l, r, p0.left_px, g);
  ASSERT_TRUE(init.ok()) << init.error();
  EXPECT_NEAR(init->disparity_px, p0.disparity_px, 0.1);
  double e2d = 0, ed = 0, ez = 0, es = 0, er = 0;
  int n = 0, lost = 0;
  // pose_at(0) has scale 1 and rotation 0 by construction.
  for (int k = 1; k < 240; ++k) {
    const Pose p = pose_at(k);
    rig.render(p, l, r);
    const TrackSample s = tracker.track(l, r, 1.0 / 30.0);
    if (s.status != TrackStatus::ok) {
      ++lost;
      continue;
    }
    const double z_true = g.focal_px * g.baseline / p.disparity_px;
    e2d += std::pow(s.left_px.x - p.left_px.x, 2) + std::pow(s.left_px.y - p.left_px.y, 2) +
           std::pow(s.right_px.x - (p.left_px.x - p.disparity_px), 2) + std::pow(s.right_px.y - p.left_px.y, 2);
    ed += std::pow(s.disparity_px - p.disparity_px, 2);
    ez += std::pow(s.position.z - z_true, 2);
    es += std::pow(s.scale / p.scale - 1.0, 2);
    er += std::pow(s.rotation_deg + p.rotation_deg, 2);  // p: counter-clockwise (OpenCV), s: clockwise
    ++n;
  }
  ASSERT_GT(n, 0);
  const double rms2d = std::sqrt(e2d / (2 * n)), rmsd = std::sqrt(ed / n), rmsz = std::sqrt(ez / n),
               rmss = std::sqrt(es / n), rmsr = std::sqrt(er / n);
  std::printf("synthetic: %d ok, %d lost; 2-D %.3f px, disparity %.3f px, depth %.3f mm, scale %.2f %%, rotation %.2f deg (RMS)\n",
              n, lost, rms2d, rmsd, rmsz, 100 * rmss, rmsr);
  EXPECT_EQ(lost, 0);
  EXPECT_LT(rms2d, 0.1);
  EXPECT_LT(rmsd, 0.1);
  EXPECT_LT(rmsz, 0.1);
  EXPECT_LT(rmss, 0.01);
  EXPECT_LT(rmsr, 0.5);
}

// Pastes a side x side square of the texture's corner over the target in both views, its top
// at row `top`, centred on the target's column.
void occlude(const cv::Mat& tex, const Pose& p, int side, int top, cv::Mat& l, cv::Mat& r) {
  const cv::Mat occ = tex(cv::Rect(0, 0, side, side));
  occ.copyTo(l(cv::Rect(cvRound(p.left_px.x) - side / 2, top, side, side)));
  occ.copyTo(r(cv::Rect(cvRound(p.left_px.x - p.disparity_px) - side / 2, top, side, side)));
}

TEST(ToolTipTracker, OccludedTargetIsLostWithoutNumbersThenReacquired) {
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 2.0, 5);
  const RectifiedGeometry g = SyntheticRig::geometry(size);
  ToolTipTracker tracker;
  cv::Mat l, r;
  Pose p{{160, 120}, 70, 1.0, 0.0};
  rig.render(p, l, r);
  ASSERT_TRUE(tracker.initialize(l, r, p.left_px, g).ok());
  int false_ok = 0, reacquired_at = -1;
  for (int k = 1; k < 60; ++k) {
    p.left_px.x = 160 + 0.3 * k;
    rig.render(p, l, r);
    const bool occluded = k >= 20 && k < 35;
    // A textured occluder (another part of the image) sweeps over the template in both views.
    if (occluded) occlude(tex, p, 90, 75, l, r);
    const TrackSample s = tracker.track(l, r, 1.0 / 30.0);
    if (occluded) {
      false_ok += s.status != TrackStatus::lost;
      EXPECT_FALSE(s.has_values());
      EXPECT_TRUE(std::isnan(s.position.z));
      EXPECT_TRUE(std::isnan(s.left_px.x));
    } else if (k >= 35 && reacquired_at < 0 && s.status == TrackStatus::reacquired) {
      reacquired_at = k;
      EXPECT_NEAR(s.left_px.x, p.left_px.x, 0.2);
      EXPECT_NEAR(s.disparity_px, p.disparity_px, 0.2);
    }
  }
  EXPECT_EQ(false_ok, 0);
  // Found again on the first free pair, reported after the confirmation frames.
  EXPECT_EQ(reacquired_at, 35 + ToolTipTrackerOptions{}.reacquire_confirm_frames);
}

TEST(ToolTipTracker, TargetTurnedWhileHiddenIsReacquiredWithItsNewPose) {
  // Issue 10: the occluded target turns by 20 deg and grows by 8 %; the last (s, theta) no
  // longer matches, the hypothesis bank does.
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 2.0, 7);
  const RectifiedGeometry g = SyntheticRig::geometry(size);
  ToolTipTracker tracker;
  cv::Mat l, r;
  Pose p{{160, 120}, 70, 1.0, 0.0};
  rig.render(p, l, r);
  ASSERT_TRUE(tracker.initialize(l, r, p.left_px, g).ok());
  int false_ok = 0, reacquired_at = -1;
  for (int k = 1; k < 80; ++k) {
    const bool occluded = k >= 10 && k < 25;
    if (k >= 10) {
      const double a = std::min(1.0, (k - 10) / 15.0);  // the turn happens while hidden
      p.rotation_deg = 20.0 * a;
      p.scale = 1.0 + 0.08 * a;
    }
    rig.render(p, l, r);
    if (occluded) occlude(tex, p, 110, 65, l, r);
    const TrackSample s = tracker.track(l, r, 1.0 / 30.0);
    if (occluded) {
      false_ok += s.status != TrackStatus::lost;
    } else if (k >= 25 && reacquired_at < 0 && s.status == TrackStatus::reacquired) {
      reacquired_at = k;
      EXPECT_NEAR(s.left_px.x, p.left_px.x, 0.2);
      EXPECT_NEAR(s.left_px.y, p.left_px.y, 0.2);
      EXPECT_NEAR(s.disparity_px, p.disparity_px, 0.2);
      EXPECT_NEAR(s.rotation_deg, -20.0, 1.0);  // TrackSample's clockwise-positive convention
      EXPECT_NEAR(s.scale, 1.08, 0.02);
    } else if (reacquired_at > 0) {
      EXPECT_EQ(s.status, TrackStatus::ok) << "frame " << k;
    }
  }
  EXPECT_EQ(false_ok, 0);
  ASSERT_GT(reacquired_at, 0);
  EXPECT_LE(reacquired_at, 25 + 30);  // within a second of the target reappearing
  std::printf("turned target: reacquired %d pairs after it reappeared\n", reacquired_at - 25);
}

TEST(ToolTipTracker, ClickNearTheBorderStartsWithASmallerTemplate) {
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 1.0, 11);
  const RectifiedGeometry g = SyntheticRig::geometry(size);
  // 26 px from the top edge: the 64 px template does not fit, a 48 px one does.
  Pose p{{160, 26}, 60, 1.0, 0.0};
  cv::Mat l, r;
  rig.render(p, l, r);
  ToolTipTracker tracker;
  auto init = tracker.initialize(l, r, p.left_px, g);
  ASSERT_TRUE(init.ok()) << init.error();
  EXPECT_EQ(tracker.initial_match().template_size, 48);
  EXPECT_NEAR(init->disparity_px, 60.0, 0.2);
  // It then tracks there, and the next initialisation away from the border is full size again.
  for (int k = 1; k < 10; ++k) {
    p.left_px.x += 0.5;
    rig.render(p, l, r);
    const TrackSample s = tracker.track(l, r, 1.0 / 30.0);
    EXPECT_EQ(s.status, TrackStatus::ok) << "frame " << k;
    EXPECT_NEAR(s.left_px.x, p.left_px.x, 0.1);
  }
  p.left_px = {160, 120};
  rig.render(p, l, r);
  ASSERT_TRUE(tracker.initialize(l, r, p.left_px, g).ok());
  EXPECT_EQ(tracker.initial_match().template_size, 64);
  // 10 px from the border: below the smallest template's 17 px, refused by a message naming it.
  p.left_px = {160, 10};
  rig.render(p, l, r);
  auto refused = tracker.initialize(l, r, p.left_px, g);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().find("from the image border"), std::string::npos) << refused.error();
}

TEST(ToolTipTracker, TemplateLeavingTheImageIsLost) {
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 1.0, 9);
  ToolTipTracker tracker;
  cv::Mat l, r;
  Pose p{{200, 120}, 60, 1.0, 0.0};
  rig.render(p, l, r);
  ASSERT_TRUE(tracker.initialize(l, r, p.left_px, SyntheticRig::geometry(size)).ok());
  TrackSample s;
  s.status = TrackStatus::ok;
  for (int k = 1; k < 40 && s.status != TrackStatus::lost; ++k) {
    p.left_px.y -= 3.0;  // moves up and out
    rig.render(p, l, r);
    s = tracker.track(l, r, 1.0 / 30.0);
    if (s.status == TrackStatus::ok) {
      EXPECT_NEAR(s.left_px.y, p.left_px.y, 0.2);
    }
  }
  EXPECT_EQ(s.status, TrackStatus::lost);
  EXPECT_EQ(s.reason, LossReason::left_image);
}

TEST(ToolTipTracker, InitialisationRefusesTexturelessClicksAndBadInput) {
  const cv::Mat flat(240, 320, CV_8U, cv::Scalar(90));
  ToolTipTracker tracker;
  const RectifiedGeometry g = SyntheticRig::geometry(flat.size());
  const auto r = tracker.initialize(flat, flat, {160, 120}, g);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("no texture"), std::string::npos) << r.error();
  EXPECT_FALSE(tracker.initialize(flat, flat, {5, 5}, g).ok());
  EXPECT_FALSE(tracker.initialize(cv::Mat(), flat, {160, 120}, g).ok());
  // Not initialised: tracking reports lost, no numbers.
  const TrackSample s = tracker.track(flat, flat, 0.033);
  EXPECT_EQ(s.status, TrackStatus::lost);
  EXPECT_TRUE(std::isnan(s.disparity_px));
}

TEST(ToolTipTracker, TexturelessAreaIsLostNotOk) {
  PALPATION_REQUIRE_IMAGE(tex, "middlebury2003_cones/im2.png");
  const cv::Size size(320, 240);
  SyntheticRig rig(tex, {225, 190}, size, 2.0, 11);
  ToolTipTracker tracker;
  cv::Mat l, r;
  Pose p{{160, 120}, 70, 1.0, 0.0};
  rig.render(p, l, r);
  ASSERT_TRUE(tracker.initialize(l, r, p.left_px, SyntheticRig::geometry(size)).ok());
  // The scene turns into a blank, saturated (specular) area with a little noise.
  cv::Mat bl(size, CV_8U, cv::Scalar(255)), br(size, CV_8U, cv::Scalar(255));
  const TrackSample s = tracker.track(bl, br, 1.0 / 30);
  EXPECT_EQ(s.status, TrackStatus::lost);
  EXPECT_TRUE(s.reason == LossReason::low_texture || s.reason == LossReason::specular) << to_string(s.reason);
}

}  // namespace
}  // namespace palpation::tracking
