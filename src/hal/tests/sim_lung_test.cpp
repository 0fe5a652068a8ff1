// Lung scenario (thesis ch. 3): quasi-periodic respiratory + cardiac motion, lateral strain
// damped in the stiff patch, landmarks rendered where truth says.
#include <hal/sim/sim_rig.h>

#include "sim_test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>

using namespace palpation::hal;
using namespace palpation::hal::sim;

namespace {

std::shared_ptr<const SimRig> lung_rig() {
  static auto rig = [] {
    SimRigOptions o;
    o.scenario = Scenario::Lung;
    o.seconds = 60.0;
    o.image_noise_sigma = 0.0;
    auto r = SimRig::create(o);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
    return r.value();
  }();
  return rig;
}

// Amplitude spectrum of a uniformly sampled signal at frequency f (Hz) (single DFT bin).
double amplitude_at(const std::vector<double>& x, double rate_hz, double f) {
  std::complex<double> s = 0;
  double mean = 0;
  for (double v : x) mean += v / x.size();
  for (std::size_t i = 0; i < x.size(); ++i) s += (x[i] - mean) * std::polar(1.0, -2 * M_PI * f * i / rate_hz);
  return 2.0 * std::abs(s) / x.size();
}

}  // namespace

TEST(SimLung, LandmarksWithSomeInTheStiffPatch) {
  const auto lm = lung_rig()->landmarks(0.0);
  ASSERT_GE(lm.size(), 12u);
  ASSERT_LE(lm.size(), 20u);
  int stiff = 0;
  for (const auto& l : lm) {
    stiff += l.in_stiff_patch;
    EXPECT_NEAR(cv::norm(l.left_px - lung_rig()->model().project_left(l.p_mm)), 0.0, 1e-9);
    EXPECT_NEAR(cv::norm(l.right_px - lung_rig()->model().project_right(l.p_mm)), 0.0, 1e-9);
    EXPECT_GT(l.p_mm.z, 50.0);
    EXPECT_LT(l.p_mm.z, 70.0);
    // Far enough from the border for a 50x50 template and its search window.
    EXPECT_GT(l.left_px.x, 60);
    EXPECT_LT(l.left_px.x, 580);
    EXPECT_GT(l.left_px.y, 50);
    EXPECT_LT(l.left_px.y, 430);
  }
  EXPECT_GE(stiff, 2);
  EXPECT_LE(stiff, static_cast<int>(lm.size()) / 2);
  EXPECT_FALSE(lung_rig()->tool_truth(0.0).visible);  // no tool in this scenario
}

TEST(SimLung, MotionHasRespiratoryAndCardiacComponents) {
  const auto rig = lung_rig();
  const double rate = 30.0;
  std::vector<double> y;
  for (int k = 0; k < 60 * 30; ++k) y.push_back(rig->landmarks(k / rate)[5].left_px.y);
  const auto [mn, mx] = std::minmax_element(y.begin(), y.end());
  const double swing_px = *mx - *mn;
  EXPECT_GT(swing_px, 20.0);   // a few mm at ~12 px/mm
  EXPECT_LT(swing_px, 120.0);
  // Find the strongest respiratory and cardiac frequencies on a fine grid.
  double best_r = 0, f_r = 0, best_c = 0, f_c = 0;
  for (double f = 0.1; f < 2.5; f += 0.005) {
    const double a = amplitude_at(y, rate, f);
    if (f < 1.0 && a > best_r) best_r = a, f_r = f;
    if (f > 1.2 && a > best_c) best_c = a, f_c = f;
  }
  EXPECT_GE(f_r, 0.165);
  EXPECT_LE(f_r, 0.355);
  EXPECT_GE(f_c, 1.48);
  EXPECT_LE(f_c, 1.72);
  EXPECT_GT(best_r, 2.0 * best_c);  // breathing dominates, the heart is smaller but present
  EXPECT_GT(best_c, 0.5);
}

TEST(SimLung, StrainIsDampedInTheStiffPatch) {
  // eq. 3.18: eps(n) = ds(n) / ds(n0) - 1 between neighbouring landmarks on a row.
  const auto rig = lung_rig();
  const auto lm0 = rig->landmarks(0.0);
  double swing_in = 0, swing_out = 0;
  int n_in = 0, n_out = 0;
  for (std::size_t i = 0; i + 1 < lm0.size(); ++i) {
    if (i % 4 == 3) continue;  // row end
    const bool both_in = lm0[i].in_stiff_patch && lm0[i + 1].in_stiff_patch;
    const bool both_out = !lm0[i].in_stiff_patch && !lm0[i + 1].in_stiff_patch;
    if (!both_in && !both_out) continue;
    const double d0 = cv::norm(lm0[i + 1].p_mm - lm0[i].p_mm);
    double lo = 1e9, hi = -1e9;
    for (double t = 0; t < 12; t += 0.1) {
      const auto lm = rig->landmarks(t);
      const double eps = cv::norm(lm[i + 1].p_mm - lm[i].p_mm) / d0 - 1.0;
      lo = std::min(lo, eps);
      hi = std::max(hi, eps);
    }
    if (both_in) swing_in += hi - lo, ++n_in;
    else swing_out += hi - lo, ++n_out;
  }
  ASSERT_GE(n_in, 1);
  ASSERT_GE(n_out, 3);
  swing_in /= n_in;
  swing_out /= n_out;
  EXPECT_GT(swing_out, 0.03);  // several % of lateral strain over a breath
  EXPECT_LT(swing_in / swing_out, 0.55);
  EXPECT_GT(swing_in / swing_out, 0.2);
}

TEST(SimLung, LandmarksAreRenderedWhereTruthSays) {
  const auto rig = lung_rig();
  const std::int64_t fa = 50, fb = 52;
  cv::Mat la, ra, lb, rb;
  rig->render(fa, la, ra);
  rig->render(fb, lb, rb);
  const cv::Mat ga = sim_test::grey(la), gb = sim_test::grey(lb), gr = sim_test::grey(ra);
  const auto ta = rig->landmarks(fa / 30.0), tb = rig->landmarks(fb / 30.0);
  const int h = 25;  // 51x51 templates as in thesis ch. 3
  for (std::size_t i : {0u, 5u, 10u, 15u}) {
    const cv::Point ia(cvRound(ta[i].left_px.x), cvRound(ta[i].left_px.y));
    const cv::Point2d frac(ta[i].left_px.x - ia.x, ta[i].left_px.y - ia.y);
    const cv::Mat patch = ga(cv::Rect(ia.x - h, ia.y - h, 2 * h + 1, 2 * h + 1)).clone();
    double score = 0;
    const cv::Point2d found = sim_test::find_patch(gb, patch, ia, 10, &score) + frac;
    EXPECT_GT(score, 0.95);
    EXPECT_LT(cv::norm(found - tb[i].left_px), 0.25) << i << ": " << found << " vs " << tb[i].left_px;
    const cv::Point2d found_r = sim_test::find_patch(gr, patch, cv::Point(cvRound(ta[i].right_px.x), ia.y), 8) + frac;
    EXPECT_LT(cv::norm(found_r - ta[i].right_px), 0.3) << i << ": " << found_r << " vs " << ta[i].right_px;
  }
  cv::Mat again;
  rig->render_eye(fa, SourceId::Left, again);
  EXPECT_EQ(cv::norm(again, la, cv::NORM_INF), 0.0);
}

// A larger sensor (the surface benchmark's unclipped 500x500 windows): the same lung, seen
// wider, the landmarks where truth says and at the same offsets from the image centre.
TEST(SimLung, LargerImagesSeeTheSameLungWider) {
  SimRigOptions o;
  o.scenario = Scenario::Lung;
  o.seconds = 2.0;
  o.image_noise_sigma = 0.0;
  o.image_width = 1024;
  o.image_height = 768;
  auto big = SimRig::create(o);
  ASSERT_TRUE(big.ok()) << big.error();
  cv::Mat l, r;
  (*big)->render(10, l, r);
  EXPECT_EQ(l.size(), cv::Size(1024, 768));
  EXPECT_EQ(r.size(), cv::Size(1024, 768));
  EXPECT_EQ((*big)->model().calibration().image_width, 1024);
  const auto tb = (*big)->landmarks(10 / 30.0), ts = lung_rig()->landmarks(10 / 30.0);
  ASSERT_EQ(tb.size(), ts.size());
  const cv::Point2d shift((1024 - 640) / 2.0, (768 - 480) / 2.0);
  for (std::size_t i = 0; i < tb.size(); ++i) EXPECT_NEAR(cv::norm(tb[i].left_px - (ts[i].left_px + shift)), 0.0, 1e-9);
  // The landmark is drawn where truth says (the first frame's patch found on frame 12).
  cv::Mat l12, r12;
  (*big)->render(12, l12, r12);
  const auto t12 = (*big)->landmarks(12 / 30.0);
  const cv::Mat g10 = sim_test::grey(l), g12 = sim_test::grey(l12);
  const cv::Point i0(cvRound(tb[0].left_px.x), cvRound(tb[0].left_px.y));
  const cv::Point2d frac(tb[0].left_px.x - i0.x, tb[0].left_px.y - i0.y);
  double score = 0;
  const cv::Point2d found =
      sim_test::find_patch(g12, g10(cv::Rect(i0.x - 25, i0.y - 25, 51, 51)).clone(), i0, 10, &score) + frac;
  EXPECT_GT(score, 0.95);
  EXPECT_LT(cv::norm(found - t12[0].left_px), 0.25) << found << " vs " << t12[0].left_px;

  o.image_width = 4000;
  EXPECT_FALSE(SimRig::create(o).ok());
  o.image_width = 1024;
  o.scenario = Scenario::Phantom;
  auto phantom = SimRig::create(o);
  ASSERT_FALSE(phantom.ok());
  EXPECT_NE(phantom.error().find("lung scenario only"), std::string::npos) << phantom.error();
}
