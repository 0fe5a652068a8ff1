// Phantom scenario of the simulated rig: determinism, rendering vs. truth, press script and
// the Hunt-Crossley law, inclusion shapes, occlusion.
#include <hal/sim/sim_rig.h>

#include "sim_test_support.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>

using namespace palpation::hal;
using namespace palpation::hal::sim;
using sim_test::find_patch;

// 51x51 like the thesis templates (it includes the distal end of the jaw: the serrations alone
// repeat), cut at the pixel nearest to `p`; `frac` is p's offset from that pixel.
struct JawPatch {
  cv::Mat patch;
  cv::Point at;
  cv::Point2d frac;
};
JawPatch cut_jaw_patch(const cv::Mat& grey, cv::Point2d p) {
  constexpr int h = 25;
  JawPatch j;
  j.at = cv::Point(cvRound(p.x), cvRound(p.y));
  j.frac = cv::Point2d(p.x - j.at.x, p.y - j.at.y);
  j.patch = grey(cv::Rect(j.at.x - h, j.at.y - h, 2 * h + 1, 2 * h + 1)).clone();
  return j;
}
using sim_test::grey;

namespace {

std::shared_ptr<const SimRig> make_rig(SimRigOptions o) {
  auto r = SimRig::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return r.ok() ? r.value() : nullptr;
}

// One shared rig per configuration keeps the suite fast (creation builds the textures).
std::shared_ptr<const SimRig> default_rig() {
  static auto rig = make_rig(SimRigOptions{});
  return rig;
}

std::shared_ptr<const SimRig> clean_rig() {  // no image or force noise
  static auto rig = [] {
    SimRigOptions o;
    o.image_noise_sigma = 0.0;
    o.force_noise_n = 0.0;
    return make_rig(o);
  }();
  return rig;
}

}  // namespace

TEST(SimPhantom, SameFrameRenderedTwiceOrOutOfOrderIsBitIdentical) {
  const auto rig = default_rig();
  ASSERT_TRUE(rig);
  cv::Mat l1, r1, l2, r2, lo, ro;
  rig->render(75, l1, r1);
  rig->render(12, lo, ro);
  rig->render(75, l2, r2);
  EXPECT_EQ(cv::norm(l1, l2, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(r1, r2, cv::NORM_INF), 0.0);
  // A second rig with the same seed renders the same pixels; render_eye equals render.
  const auto twin = make_rig(SimRigOptions{});
  cv::Mat lt;
  twin->render_eye(75, SourceId::Left, lt);
  EXPECT_EQ(cv::norm(l1, lt, cv::NORM_INF), 0.0);
  // Left and right noise are independent samples: same scene, different eye, different pixels.
  EXPECT_GT(cv::norm(l1, r1, cv::NORM_L1) / l1.total(), 1.0);
}

TEST(SimPhantom, DifferentSeedsDiffer) {
  SimRigOptions o;
  o.seed = 99;
  const auto other = make_rig(o);
  cv::Mat a, b;
  default_rig()->render_eye(0, SourceId::Left, a);
  other->render_eye(0, SourceId::Left, b);
  EXPECT_GT(cv::norm(a, b, cv::NORM_L1) / a.total(), 10.0);
  EXPECT_NE(default_rig()->presses()[1].contact_mm, other->presses()[1].contact_mm);
}

TEST(SimPhantom, ImageNoiseHasTheConfiguredSigma) {
  cv::Mat noisy, clean;
  default_rig()->render_eye(5, SourceId::Left, noisy);
  clean_rig()->render_eye(5, SourceId::Left, clean);
  cv::Mat diff;
  cv::subtract(noisy, clean, diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff.reshape(1), mean, sd);
  EXPECT_NEAR(mean[0], 0.0, 0.1);
  EXPECT_NEAR(sd[0], 2.0, 0.15);  // default image_noise_sigma (clipping at 0/255 is rare)
}

TEST(SimPhantom, ToolTruthIsConsistentWithTheStereoModel) {
  const auto rig = default_rig();
  const StereoModel& m = rig->model();
  for (double t : {0.0, 1.7, 4.05, 9.3}) {
    const ToolTruth tt = rig->tool_truth(t);
    EXPECT_NEAR(cv::norm(tt.left_px - m.project_left(tt.tip_mm)), 0.0, 1e-9);
    EXPECT_NEAR(cv::norm(tt.right_px - m.project_right(tt.tip_mm)), 0.0, 1e-9);
    EXPECT_NEAR(tt.disparity_px, m.disparity_px(tt.tip_mm.z), 1e-9);
    EXPECT_TRUE(tt.visible);
  }
  const ToolTruth t0 = rig->tool_truth(0.0);
  EXPECT_DOUBLE_EQ(t0.scale, 1.0);
  EXPECT_DOUBLE_EQ(t0.rotation_deg, 0.0);
}

TEST(SimPhantom, JawTipIsRenderedWhereTruthSays) {
  // Track the jaw between two frames of a press (pure translation along the normal plus a
  // slight scale change): a patch cut at the truth of frame a is found at the truth of frame b,
  // and in the right image at the right-eye truth.
  const auto rig = clean_rig();
  const auto press = rig->presses().at(1);
  const double fps = rig->options().fps;
  const auto fa = static_cast<std::int64_t>(std::ceil((press.t_contact_s + 0.2) * fps));
  const std::int64_t fb = fa + 2;
  cv::Mat la, ra, lb, rb;
  rig->render(fa, la, ra);
  rig->render(fb, lb, rb);
  const ToolTruth ta = rig->tool_truth(fa / fps), tb = rig->tool_truth(fb / fps);
  ASSERT_TRUE(ta.in_contact && tb.in_contact);
  ASSERT_GT(cv::norm(tb.left_px - ta.left_px), 1.5);  // the tip really moved
  const cv::Mat ga = grey(la), gb = grey(lb), gr = grey(ra);
  const JawPatch jaw = cut_jaw_patch(ga, ta.left_px);
  const cv::Point ia = jaw.at;
  const cv::Point2d frac = jaw.frac;
  const cv::Mat& patch = jaw.patch;
  double score = 0;
  const cv::Point2d found = find_patch(gb, patch, ia, 12, &score) + frac;
  EXPECT_GT(score, 0.9);
  EXPECT_LT(cv::norm(found - tb.left_px), 0.3) << found << " vs " << tb.left_px;
  RecordProperty("left_error_px", std::to_string(cv::norm(found - tb.left_px)));
  const cv::Point2d found_r = find_patch(gr, patch, cv::Point(cvRound(ta.right_px.x), ia.y), 12, &score) + frac;
  EXPECT_GT(score, 0.9);
  EXPECT_LT(std::abs(found_r.x - ta.right_px.x), 0.4) << found_r << " vs " << ta.right_px;
  EXPECT_LT(std::abs(found_r.y - ta.right_px.y), 0.3);
}

TEST(SimPhantom, PressesReachTheTargetForceAndStiffIndentsLess) {
  const auto rig = clean_rig();
  const auto& o = rig->options();
  const auto presses = rig->presses();
  ASSERT_GE(presses.size(), 8u);
  EXPECT_EQ(presses.size(), static_cast<std::size_t>(std::floor((o.seconds - 0.5) / 2.7)));
  double dmax_stiff = 0, dmin_soft = 1e9;
  int n_stiff = 0, n_soft = 0;
  for (const auto& p : presses) {
    EXPECT_GE(p.peak_force_n, o.target_force_n - o.operator_error_n - 1e-9);
    EXPECT_LE(p.peak_force_n, o.target_force_n + o.operator_error_n + 1e-9);
    EXPECT_LT(p.t_contact_s, p.t_peak_s);
    EXPECT_LT(p.t_peak_s, p.t_release_s);
    EXPECT_LT(p.t_release_s - p.t_peak_s, p.t_peak_s - p.t_contact_s);  // unloading is faster than loading
    EXPECT_LE(p.d_max_mm, p.max_indentation_mm);
    EXPECT_NEAR(p.hc_lambda, o.hc_lambda_ratio * p.hc_k, 1e-12);
    // The sampled force peaks where the truth says, at the truth's value.
    const auto s = rig->force_samples(p.t_contact_s, p.t_release_s);
    const auto best = std::max_element(s.begin(), s.end(), [](auto& a, auto& b) { return a.f_n < b.f_n; });
    EXPECT_NEAR(best->f_n, p.peak_force_n, 2e-3);
    EXPECT_NEAR(best->time_s, p.t_peak_s, 1.5e-3);
    // The tool is at the peak indentation then, along the plane normal from the contact point.
    const ToolTruth tt = rig->tool_truth(p.t_peak_s);
    EXPECT_NEAR(tt.indentation_mm, p.d_max_mm, 1e-9);
    EXPECT_NEAR(cv::norm(tt.tip_mm - p.contact_mm), p.d_max_mm, 1e-9);
    EXPECT_NEAR(tt.force_n, p.peak_force_n, 1e-9);
    if (p.stiff && p.hc_k > 0.9 * o.stiff_k) {
      dmax_stiff = std::max(dmax_stiff, p.d_max_mm);
      ++n_stiff;
    } else if (!p.stiff && p.hc_k < 1.1 * o.soft_k) {
      dmin_soft = std::min(dmin_soft, p.d_max_mm);
      ++n_soft;
    }
  }
  ASSERT_GE(n_stiff, 2);
  ASSERT_GE(n_soft, 2);
  EXPECT_LT(dmax_stiff, dmin_soft);
  // Thesis 2.6: ~5 mm in the stiff and ~10 mm in the soft region at 8 N.
  EXPECT_LT(dmax_stiff, 6.5);
  EXPECT_GT(dmin_soft, 7.5);
}

TEST(SimPhantom, IndentationFollowsHuntCrossley) {
  const auto rig = clean_rig();
  const auto p = rig->presses().at(0);
  const double dt = 1e-6;
  int checked = 0;
  for (double t = p.t_contact_s + 0.02; t < p.t_release_s - 0.02; t += 0.01) {
    const double x = rig->tool_truth(t).indentation_mm;
    const double xdot = (rig->tool_truth(t + dt).indentation_mm - rig->tool_truth(t - dt).indentation_mm) / (2 * dt);
    const double hc = p.hc_k * std::pow(x, p.hc_n) + p.hc_lambda * std::pow(x, p.hc_n) * xdot;  // eq. 2.19
    EXPECT_NEAR(rig->tool_truth(t).force_n, std::max(0.0, hc), 1e-4 * (1 + std::abs(hc))) << t;
    ++checked;
  }
  EXPECT_GT(checked, 100);
  // Slow speed (just before the deepest point, where xdot -> 0): F ~ K x^n.
  double t_deep = p.t_contact_s, x_deep = 0;
  for (double t = p.t_contact_s; t < p.t_release_s; t += 1e-3) {
    if (rig->tool_truth(t).indentation_mm > x_deep) {
      x_deep = rig->tool_truth(t).indentation_mm;
      t_deep = t;
    }
  }
  EXPECT_NEAR(x_deep, p.max_indentation_mm, 1e-4);
  const ToolTruth slow = rig->tool_truth(t_deep - 0.005);
  const double elastic = p.hc_k * std::pow(slow.indentation_mm, p.hc_n);
  EXPECT_NEAR(slow.force_n / elastic, 1.0, 0.01);
}

TEST(SimPhantom, PressingIsAlongATiltedPlaneNormal) {
  const auto rig = clean_rig();
  const auto ps = rig->presses();
  const cv::Vec3d a(ps[0].contact_mm), b(ps[2].contact_mm), c(ps[5].contact_mm);
  cv::Vec3d n = (b - a).cross(c - a);
  n /= cv::norm(n);
  if (n[2] > 0) n = -n;
  const double off_axis_deg = std::acos(-n[2]) * 180.0 / M_PI;
  EXPECT_GT(off_axis_deg, 20.0);
  EXPECT_LT(off_axis_deg, 35.0);
  for (const auto& p : ps) EXPECT_NEAR((cv::Vec3d(p.contact_mm) - a).dot(n), 0.0, 1e-9);  // all on one plane
  const ToolTruth tt = rig->tool_truth(ps[3].t_peak_s);
  const cv::Vec3d d = cv::Vec3d(tt.tip_mm) - cv::Vec3d(ps[3].contact_mm);
  EXPECT_NEAR(cv::norm(d.cross(n)), 0.0, 1e-9);  // pushed straight along the normal
  EXPECT_GT(d.dot(-n), 0.0);                     // into the tissue
}

TEST(SimPhantom, ToolScaleAndRotationVaryOverTheRun) {
  const auto rig = clean_rig();
  double smin = 10, smax = 0, rmax = 0;
  for (double t = 0; t < rig->options().seconds; t += 0.05) {
    const ToolTruth tt = rig->tool_truth(t);
    smin = std::min(smin, tt.scale);
    smax = std::max(smax, tt.scale);
    rmax = std::max(rmax, std::abs(tt.rotation_deg));
    EXPECT_TRUE(tt.visible) << t;
  }
  EXPECT_GT(smin, 0.72);
  EXPECT_LT(smax, 1.35);
  EXPECT_GT(smax / smin, 1.35);
  EXPECT_LE(rmax, rig->options().tool_rotation_deg + 2.0);
  EXPECT_GT(rmax, 0.6 * rig->options().tool_rotation_deg);
}

TEST(SimPhantom, StiffnessMapAndMaskMatchThePresses) {
  const auto rig = clean_rig();
  const cv::Mat k = rig->stiffness_map_left(), mask = rig->inclusion_mask_left();
  ASSERT_EQ(k.type(), CV_32F);
  ASSERT_EQ(mask.type(), CV_8U);
  ASSERT_EQ(k.size(), cv::Size(640, 480));
  const auto& o = rig->options();
  for (const auto& p : rig->presses()) {
    const cv::Point px(cvRound(p.contact_left_px.x), cvRound(p.contact_left_px.y));
    const cv::Rect nb(px.x - 2, px.y - 2, 5, 5);
    double mn, mx;
    cv::minMaxLoc(mask(nb), &mn, &mx);
    if (mn != mx) continue;  // on the boundary: pixel rounding decides
    EXPECT_EQ(mx > 0, p.stiff) << p.index;
    EXPECT_NEAR(k.at<float>(px), p.hc_k, 0.02 * o.stiff_k) << p.index;
  }
  // K is soft_k far from the inclusion and stiff_k deep inside.
  double kmin, kmax;
  cv::minMaxLoc(k, &kmin, &kmax);
  EXPECT_NEAR(kmin, o.soft_k, 1e-3);
  EXPECT_NEAR(kmax, o.stiff_k, 1e-3);
}

TEST(SimPhantom, InclusionShapes) {
  std::map<TumorShape, cv::Mat> masks;
  for (TumorShape s : {TumorShape::Oval, TumorShape::Arbitrary, TumorShape::Multi, TumorShape::None}) {
    SimRigOptions o;
    o.tumor = s;
    o.seconds = 3.0;  // one press is enough here
    masks[s] = make_rig(o)->inclusion_mask_left();
  }
  const auto blobs = [](const cv::Mat& m) {
    std::vector<std::vector<cv::Point>> c;
    cv::findContours(m.clone(), c, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    return c;
  };
  EXPECT_EQ(cv::countNonZero(masks[TumorShape::None]), 0);
  const auto oval = blobs(masks[TumorShape::Oval]);
  ASSERT_EQ(oval.size(), 1u);
  const cv::RotatedRect e = cv::fitEllipse(oval[0]);
  EXPECT_GT(std::max(e.size.width, e.size.height) / std::min(e.size.width, e.size.height), 1.2);  // oval, not round
  const auto arb = blobs(masks[TumorShape::Arbitrary]);
  ASSERT_EQ(arb.size(), 1u);
  std::vector<cv::Point> hull;
  cv::convexHull(arb[0], hull);
  EXPECT_GT(cv::contourArea(hull), 1.06 * cv::contourArea(arb[0]));  // non-convex
  const auto multi = blobs(masks[TumorShape::Multi]);
  EXPECT_GE(multi.size(), 2u);
  EXPECT_LE(multi.size(), 3u);
  for (const auto& m : masks) {
    if (m.first != TumorShape::None) {
      EXPECT_GT(cv::countNonZero(m.second), 1500) << to_string(m.first);
    }
  }
}

TEST(SimPhantom, OccluderHidesTheToolForTheDefinedInterval) {
  SimRigOptions o;
  o.seconds = 8.0;
  o.occlusion = true;
  o.occlusion_start_s = 4.0;
  o.occlusion_duration_s = 1.0;
  o.image_noise_sigma = 0.0;
  const auto occ = make_rig(o);
  o.occlusion = false;
  const auto plain = make_rig(o);
  for (double t : {4.0, 4.5, 5.0}) EXPECT_FALSE(occ->tool_truth(t).visible) << t;
  for (double t : {1.0, 3.0, 6.5}) EXPECT_TRUE(occ->tool_truth(t).visible) << t;
  cv::Mat a, b;
  const std::int64_t f = 135;  // 4.5 s
  occ->render_eye(f, SourceId::Right, a);
  plain->render_eye(f, SourceId::Right, b);
  const ToolTruth tt = occ->tool_truth(f / o.fps);
  const cv::Rect around(cvRound(tt.right_px.x) - 10, cvRound(tt.right_px.y) - 10, 21, 21);
  EXPECT_GT(cv::norm(a(around), b(around), cv::NORM_L1) / (21 * 21 * 3), 20.0);
  occ->render_eye(60, SourceId::Right, a);  // 2 s: no occluder yet
  plain->render_eye(60, SourceId::Right, b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(SimPhantom, BadOptionsAreRejectedWithAReason) {
  SimRigOptions o;
  o.fps = 0;
  auto r = SimRig::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("fps"), std::string::npos);
  o = SimRigOptions{};
  o.presses = 40;
  o.seconds = 10;
  r = SimRig::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("presses"), std::string::npos);
  EXPECT_FALSE(parse_scenario("lungs").ok());
  EXPECT_FALSE(parse_tumor("round").ok());
  EXPECT_EQ(parse_tumor("multi").value(), TumorShape::Multi);
}

// Issue 9: the variable operator draws per press what a real operator and real tissue vary.
TEST(SimPhantom, VariableOperatorDrawsEachPressWithinItsRanges) {
  SimRigOptions o;
  o.force_noise_n = 0.0;
  o.operator_error_n = 2.0;
  o.presses = 24;
  o.seconds = 0.5 + 24 * 5.25;  // room for the slowest presses: none is compressed
  o.tumor = TumorShape::None;
  o.variability = OperatorVariability::variable();
  const auto rig = make_rig(o);
  const auto presses = rig->presses();
  ASSERT_EQ(presses.size(), 24u);
  const auto& v = o.variability;
  const double soft_depth = std::pow(o.target_force_n / o.soft_k, 1.0 / o.hc_n);  // 10.08 mm
  double load_lo = 1e9, load_hi = 0, n_lo = 1e9, n_hi = 0, depth_lo = 1e9, depth_hi = 0;
  for (std::size_t i = 0; i < presses.size(); ++i) {
    const auto& p = presses[i];
    EXPECT_GE(p.load_s, v.load_s_min);
    EXPECT_LE(p.load_s, v.load_s_max);
    EXPECT_GE(p.unload_s, v.unload_s_min);
    EXPECT_LE(p.unload_s, v.unload_s_max);
    EXPECT_GE(p.hc_n, v.hc_n_min);
    EXPECT_LE(p.hc_n, v.hc_n_max);
    EXPECT_GE(p.hc_lambda / p.hc_k, v.lambda_ratio_min - 1e-12);
    EXPECT_LE(p.hc_lambda / p.hc_k, v.lambda_ratio_max + 1e-12);
    EXPECT_GE(p.peak_force_n, o.target_force_n - 2.0 - 1e-9);
    EXPECT_LE(p.peak_force_n, o.target_force_n + 2.0 + 1e-9);
    // Healthy tissue everywhere: the elastic depth at 8 N is the tissue's within +/-10 %.
    EXPECT_GE(p.elastic_depth_at_target_mm, 0.9 * soft_depth - 1e-9);
    EXPECT_LE(p.elastic_depth_at_target_mm, 1.1 * soft_depth + 1e-9);
    if (i > 0) {
      EXPECT_GT(p.t_contact_s, presses[i - 1].t_release_s);
    }
    // Sampled force and tool truth follow this press's own timing: the force peaks at its peak.
    const auto s = rig->force_samples(p.t_contact_s, p.t_release_s);
    const auto best = std::max_element(s.begin(), s.end(), [](auto& a, auto& b) { return a.f_n < b.f_n; });
    EXPECT_NEAR(best->f_n, p.peak_force_n, 2e-3);
    EXPECT_NEAR(rig->tool_truth(p.t_peak_s).indentation_mm, p.d_max_mm, 1e-9);
    EXPECT_NEAR(p.t_release_s - p.t_contact_s, p.load_s + p.unload_s, 1e-9);
    load_lo = std::min(load_lo, p.load_s), load_hi = std::max(load_hi, p.load_s);
    n_lo = std::min(n_lo, p.hc_n), n_hi = std::max(n_hi, p.hc_n);
    depth_lo = std::min(depth_lo, p.elastic_depth_at_target_mm), depth_hi = std::max(depth_hi, p.elastic_depth_at_target_mm);
  }
  // ... and they do vary: 24 uniform draws cover most of each range.
  EXPECT_GT(load_hi - load_lo, 0.6);
  EXPECT_GT(n_hi - n_lo, 0.25);
  EXPECT_GT(depth_hi / depth_lo, 1.12);
  // The same seed presses the same points with or without variability.
  SimRigOptions steady = o;
  steady.variability = OperatorVariability{};
  const auto same = make_rig(steady)->presses();
  ASSERT_EQ(same.size(), presses.size());
  for (std::size_t i = 0; i < presses.size(); ++i) EXPECT_NEAR(cv::norm(same[i].contact_mm - presses[i].contact_mm), 0.0, 1e-9);
}

TEST(SimPhantom, VariableOperatorRejectsEmptyRanges) {
  SimRigOptions o;
  o.variability = OperatorVariability::variable();
  o.variability.load_s_max = 1.0;  // below the minimum
  const auto rig = SimRig::create(o);
  ASSERT_FALSE(rig);
  EXPECT_NE(rig.error().find("load_s"), std::string::npos) << rig.error();
  EXPECT_TRUE(parse_operator("variable").value());
  EXPECT_FALSE(parse_operator("steady").value());
  EXPECT_FALSE(parse_operator("sloppy"));
}

// Issue 10: the tool leaves the view through the nearest border and comes back at another pose.
namespace {

constexpr double kExitStart = 6.0, kExitOut = 1.5;  // phases: leave 0.3 s, out, enter 0.5 s, hold 0.5 s, blend 1 s

SimRigOptions exit_options() {
  SimRigOptions o;
  o.seconds = 14.0;
  o.image_noise_sigma = 0.0;
  o.tool_exit = true;
  o.tool_exit_start_s = kExitStart;
  o.tool_exit_duration_s = kExitOut;
  return o;
}

// The 64 px template area around a point lies inside a 640 x 480 image.
bool area_inside(const cv::Point2d& p) { return p.x >= 32 && p.y >= 32 && p.x <= 639 - 32 && p.y <= 479 - 32; }
bool point_inside(const cv::Point2d& p) { return p.x >= 0 && p.y >= 0 && p.x <= 639 && p.y <= 479; }

}  // namespace

TEST(SimPhantom, ToolExitHidesThePointThenShowsItAgain) {
  const SimRigOptions o = exit_options();
  const auto rig = make_rig(o);
  ASSERT_TRUE(rig);
  const double t_out = kExitStart + 0.3, t_in = t_out + kExitOut, t_back = t_in + 0.5, t_end = t_back + 1.5;
  int hidden = 0, transitions = 0;
  bool prev = true;
  double first_hidden = -1, last_hidden = -1;
  for (std::int64_t k = 0; k < rig->frame_count(); ++k) {
    const double t = k / o.fps;
    const ToolTruth tt = rig->tool_truth(t);
    // visible is exactly "the template area is inside both images" (no occluder here).
    EXPECT_EQ(tt.visible, area_inside(tt.left_px) && area_inside(tt.right_px)) << t;
    if (t < kExitStart || t >= t_back) {
      EXPECT_TRUE(tt.visible) << t;
    }
    if (t >= t_out && t < t_in) {  // fully out: the point itself is outside both images
      EXPECT_FALSE(point_inside(tt.left_px) || point_inside(tt.right_px)) << t << " " << tt.left_px << " " << tt.right_px;
    }
    if (t >= kExitStart && t < t_end) {  // no press while the tool is away
      EXPECT_FALSE(tt.in_contact) << t;
      EXPECT_EQ(tt.force_n, 0.0) << t;
    }
    transitions += tt.visible != prev;
    prev = tt.visible;
    if (!tt.visible) {
      ++hidden;
      if (first_hidden < 0) first_hidden = t;
      last_hidden = t;
    }
  }
  EXPECT_EQ(transitions, 2);  // one hidden interval
  EXPECT_GT(first_hidden, kExitStart);
  EXPECT_LT(first_hidden, t_out);
  EXPECT_GT(last_hidden, t_in);
  EXPECT_LT(last_hidden, t_back);
  EXPECT_GE(hidden, static_cast<int>(kExitOut * o.fps));
  RecordProperty("hidden_frames", hidden);
}

TEST(SimPhantom, ToolExitComesBackTurnedNearerAndElsewhere) {
  for (const auto& [rot, scale] : {std::pair{25.0, 1.1}, std::pair{-15.0, 1.25}, std::pair{40.0, 1.0}}) {
    SimRigOptions o = exit_options();
    o.tool_exit_rotation_deg = rot;
    o.tool_exit_scale = scale;
    const auto rig = make_rig(o);
    ASSERT_TRUE(rig);
    const double t_back = kExitStart + 0.3 + kExitOut + 0.5;
    const ToolTruth left = rig->tool_truth(kExitStart), back = rig->tool_truth(t_back);
    ASSERT_TRUE(left.visible && back.visible);
    EXPECT_NEAR(std::remainder(back.rotation_deg - left.rotation_deg, 360.0), rot, 1e-6) << rot;
    EXPECT_NEAR(back.scale / left.scale, scale, 1e-6) << scale;
    EXPECT_GT(cv::norm(back.left_px - left.left_px), 40.0);  // 5 mm along the phantom, about 70 px
    EXPECT_LT(back.tip_mm.z, left.tip_mm.z + 1e-9);          // higher above the tissue, nearer the camera
    // The pose is held 0.5 s after the re-entry.
    const ToolTruth held = rig->tool_truth(t_back + 0.45);
    EXPECT_NEAR(cv::norm(held.tip_mm - back.tip_mm), 0.0, 1e-9);
  }
}

TEST(SimPhantom, ToolExitRendersTheToolGoneAndBackWhereTruthSays) {
  const SimRigOptions o = exit_options();
  const auto rig = make_rig(o);
  SimRigOptions plain_o = o;
  plain_o.tool_exit = false;
  const auto plain = make_rig(plain_o);
  ASSERT_TRUE(rig && plain);
  const double fps = o.fps;
  const auto frame_at = [&](double t) { return static_cast<std::int64_t>(std::floor(t * fps + 1e-9)); };
  // Before the exit, and once the episode and the press it skipped are over, the frames are the
  // script's, pixel for pixel.
  const double t_end = kExitStart + 0.3 + kExitOut + 0.5 + 0.5 + 1.0;
  for (const std::int64_t f : {frame_at(kExitStart) - 1, frame_at(t_end + 2.7), rig->frame_count() - 1}) {
    cv::Mat a, b;
    rig->render_eye(f, SourceId::Left, a);
    plain->render_eye(f, SourceId::Left, b);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << f;
  }
  // While out, the jaw is gone from where it left.
  const ToolTruth left = rig->tool_truth(kExitStart);
  const cv::Rect box(cvRound(left.left_px.x) - 20, cvRound(left.left_px.y) - 20, 41, 41);
  cv::Mat before, out;
  rig->render_eye(frame_at(kExitStart), SourceId::Left, before);
  rig->render_eye(frame_at(kExitStart + 0.3 + 0.5 * kExitOut), SourceId::Left, out);
  EXPECT_GT(cv::norm(before(box), out(box), cv::NORM_L1) / (41 * 41 * 3), 20.0);
  // After the re-entry the jaw is where the truth says: a patch cut at the end of the hold is
  // found at the truth of a frame early in the blend (left) and at the right-eye truth.
  const std::int64_t fa = frame_at(kExitStart + 0.3 + kExitOut + 0.5 + 0.5) - 1, fb = fa + 4;
  cv::Mat la, ra, lb, rb;
  rig->render(fa, la, ra);
  rig->render(fb, lb, rb);
  const ToolTruth ta = rig->tool_truth(fa / fps), tb = rig->tool_truth(fb / fps);
  ASSERT_TRUE(ta.visible && tb.visible);
  const cv::Mat ga = grey(la), gb = grey(lb), gr = grey(ra);
  const JawPatch jaw = cut_jaw_patch(ga, ta.left_px);
  const cv::Point ia = jaw.at;
  const cv::Point2d frac = jaw.frac;
  const cv::Mat& patch = jaw.patch;
  double score = 0;
  const cv::Point2d found = find_patch(gb, patch, ia, 12, &score) + frac;
  EXPECT_GT(score, 0.9);
  EXPECT_LT(cv::norm(found - tb.left_px), 0.5) << found << " vs " << tb.left_px;
  const cv::Point2d found_r = find_patch(gr, patch, cv::Point(cvRound(ta.right_px.x), ia.y), 12, &score) + frac;
  EXPECT_GT(score, 0.8);  // lower than in contact: the tissue in the patch is 5-9 mm behind the jaw (other disparity)
  EXPECT_LT(std::abs(found_r.x - ta.right_px.x), 0.5) << found_r << " vs " << ta.right_px;
}

TEST(SimPhantom, ToolExitSkipsThePressesItOverlapsAndIsDeterministic) {
  const SimRigOptions o = exit_options();
  const auto rig = make_rig(o), twin = make_rig(o);
  SimRigOptions plain_o = o;
  plain_o.tool_exit = false;
  const auto plain = make_rig(plain_o);
  const auto presses = rig->presses(), all = plain->presses();
  const double t_end = kExitStart + 0.3 + kExitOut + 0.5 + 0.5 + 1.0;
  EXPECT_LT(presses.size(), all.size());
  EXPECT_GE(presses.size(), all.size() - 2);
  std::size_t j = 0;
  for (const auto& p : all) {
    const bool overlaps = p.t_contact_s - 0.3 < t_end && p.t_release_s + 0.25 > kExitStart;  // descent .. lift
    if (overlaps) continue;
    ASSERT_LT(j, presses.size());
    EXPECT_EQ(presses[j].index, p.index);
    EXPECT_NEAR(presses[j].peak_force_n, p.peak_force_n, 1e-12);
    ++j;
  }
  EXPECT_EQ(j, presses.size());
  // Same seed, same run.
  for (double t : {kExitStart + 0.2, kExitStart + 1.0, kExitStart + 2.0, kExitStart + 3.0}) {
    EXPECT_EQ(rig->tool_truth(t).tip_mm, twin->tool_truth(t).tip_mm) << t;
  }
  cv::Mat a, b;
  rig->render_eye(195, SourceId::Right, a);  // 6.5 s: out
  twin->render_eye(195, SourceId::Right, b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(SimPhantom, WithoutToolExitItsOptionsChangeNothing) {
  SimRigOptions o;
  o.seconds = 12.0;
  SimRigOptions tuned = o;
  tuned.tool_exit_start_s = 3.0;
  tuned.tool_exit_duration_s = 2.0;
  tuned.tool_exit_rotation_deg = -30.0;
  tuned.tool_exit_scale = 1.3;
  tuned.tool_exit_offset_mm = 8.0;
  const auto a = make_rig(o), b = make_rig(tuned);
  for (std::int64_t f : {0, 95, 100, 200, 359}) {
    cv::Mat la, ra, lb, rb;
    a->render(f, la, ra);
    b->render(f, lb, rb);
    EXPECT_EQ(cv::norm(la, lb, cv::NORM_INF), 0.0) << f;
    EXPECT_EQ(cv::norm(ra, rb, cv::NORM_INF), 0.0) << f;
  }
  for (std::int64_t f = 0; f < a->frame_count(); ++f) {
    const ToolTruth ta = a->tool_truth(f / o.fps), tb = b->tool_truth(f / o.fps);
    EXPECT_EQ(ta.tip_mm, tb.tip_mm);
    EXPECT_EQ(ta.force_n, tb.force_n);
    EXPECT_TRUE(ta.visible && tb.visible);
  }
  EXPECT_EQ(a->presses().size(), b->presses().size());
}

TEST(SimPhantom, ToolExitRejectsBadOptionsWithAReason) {
  const auto error_of = [](SimRigOptions o) {
    auto r = SimRig::create(o);
    return r.ok() ? std::string() : r.error();
  };
  SimRigOptions o = exit_options();
  o.tool_exit_scale = 0.9;
  EXPECT_NE(error_of(o).find("tool_exit_scale"), std::string::npos) << error_of(o);
  o = exit_options();
  o.tool_exit_rotation_deg = 75.0;
  EXPECT_NE(error_of(o).find("tool_exit_rotation_deg"), std::string::npos) << error_of(o);
  o = exit_options();
  o.tool_exit_duration_s = 0.0;
  EXPECT_NE(error_of(o).find("tool_exit_duration_s"), std::string::npos) << error_of(o);
  o = exit_options();
  o.tool_exit_offset_mm = -1.0;
  EXPECT_NE(error_of(o).find("tool_exit_offset_mm"), std::string::npos) << error_of(o);
  o = exit_options();
  o.scenario = Scenario::Stage;
  EXPECT_NE(error_of(o).find("phantom scenario only"), std::string::npos) << error_of(o);
  EXPECT_EQ(error_of(exit_options()), "");
}
