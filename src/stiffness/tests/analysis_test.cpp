#include "synthetic_palpation.h"

#include <stiffness/analysis.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

using namespace palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;

namespace {

PalpationAnalysis run(const syn::Session& s, const AnalysisOptions& o = {}) {
  auto prepared = prepare_log(s.log);
  EXPECT_TRUE(prepared.ok()) << (prepared.ok() ? "" : prepared.error());
  auto a = analyze_palpation(prepared->log, cv::Size(640, 480), o);
  EXPECT_TRUE(a.ok()) << (a.ok() ? "" : a.error());
  return a.value();
}

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

}  // namespace

TEST(Analysis, FindsEveryPressWithItsContactPointAndDirection) {
  syn::Options o;
  o.seed = 3;
  o.cols = 4;
  o.rows = 4;
  const auto s = syn::generate(o);
  const auto a = run(s);
  ASSERT_EQ(a.points.size(), s.presses.size());
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const auto& p = a.points[i];
    EXPECT_EQ(p.press.flags, kPressOk) << i;
    EXPECT_LT(cv::norm(p.press.contact_px - s.presses[i].contact_px), 3.0) << i;
    const double angle = std::acos(std::min(1.0, p.press.direction.dot(s.normal_in))) * 180 / CV_PI;
    EXPECT_LT(angle, 2.0) << i;
    EXPECT_NEAR(p.press.peak_force_n, s.presses[i].peak_force_n, 0.1) << i;
    EXPECT_NEAR(p.d_max_mm, s.presses[i].d_max_mm, 0.1 + 0.02 * s.presses[i].d_max_mm) << i << " K " << p.hc.k << "/" << s.presses[i].k << " n " << p.hc.n << " off " << p.contact_offset_mm << " " << to_string(p.hc.status) << " peak " << p.press.peak_force_n;
    if (std::isfinite(s.presses[i].depth_at_target_mm)) {
      EXPECT_NEAR(p.depth_at_target_mm, s.presses[i].depth_at_target_mm, 0.1 + 0.02 * s.presses[i].depth_at_target_mm) << i;
      EXPECT_FALSE(p.depth_extrapolated);
    }
  }
}

TEST(Analysis, HuntCrossleyRecoveredWithin5PercentNoiselessAnd15PercentWithForceNoise) {
  for (double noise : {0.0, 0.05}) {
    syn::Options o;
    o.seed = 2;
    o.cols = 5;
    o.rows = 3;
    o.force_noise_n = noise;
    o.position_noise_mm = 0.0;
    o.pixel_noise_px = 0;
    const auto s = syn::generate(o);
    const auto a = run(s);
    ASSERT_EQ(a.points.size(), s.presses.size());
    std::vector<double> ek;
    for (std::size_t i = 0; i < a.points.size(); ++i) {
      const auto& p = a.points[i];
      ASSERT_TRUE(p.hc.ok()) << i;
      const double tol = noise == 0 ? 0.05 : 0.15;
      EXPECT_LT(rel(p.hc.n, s.presses[i].n), tol) << i;
      EXPECT_LT(rel(p.hc.lambda, s.presses[i].lambda), tol) << i;
      ek.push_back(rel(p.hc.k, s.presses[i].k));
      if (noise == 0) {
        EXPECT_LT(ek.back(), 0.05) << i;
      } else {  // the reported standard error covers the actual error
        EXPECT_LT(std::abs(p.hc.k - s.presses[i].k), 4 * p.hc.se_k) << i;
      }
    }
    std::sort(ek.begin(), ek.end());
    EXPECT_LT(ek[ek.size() / 2], noise == 0 ? 0.01 : 0.10);        // median
    EXPECT_LT(ek[ek.size() * 9 / 10], noise == 0 ? 0.05 : 0.15);   // 90th percentile
  }
}

TEST(Analysis, OvalGroupingMatchesTheTruthAndHomogeneousHasNoContrast) {
  syn::Options o;
  o.seed = 6;
  o.cols = 5;
  o.rows = 4;
  const auto s = syn::generate(o);
  const auto a = run(s);
  ASSERT_TRUE(a.contrast()) << a.message;
  int correct = 0;
  for (std::size_t i = 0; i < a.points.size(); ++i) correct += (a.points[i].cls == StiffnessClass::Stiff) == s.presses[i].stiff;
  EXPECT_GE(correct, 19);
  EXPECT_GE(a.regions.regions.size(), 1u);
  ASSERT_TRUE(a.rectangle.has_value());
  o.shape = syn::Shape::None;
  const auto none = run(syn::generate(o));
  EXPECT_EQ(none.status, AnalysisStatus::NoContrast) << none.message;
  EXPECT_TRUE(none.regions.regions.empty());
  EXPECT_FALSE(none.rectangle.has_value());
}

TEST(Analysis, ShortPressIsExtrapolatedToTheTargetAndFlagged) {
  syn::Options o;
  o.seed = 8;
  o.cols = 3;
  o.rows = 1;
  o.operator_error_n = 0;
  o.peak_override_n = {7.0, std::nan(""), 4.5};
  o.shape = syn::Shape::None;
  const auto s = syn::generate(o);
  const auto a = run(s);
  ASSERT_EQ(a.points.size(), 3u);
  EXPECT_TRUE(a.points[0].depth_extrapolated);
  // The same tissue point pressed to the target: its depth at 8 N on the loading curve.
  o.peak_override_n[0] = 8.3;
  const auto full = syn::generate(o);
  ASSERT_NEAR(full.presses[0].k, s.presses[0].k, 1e-12);
  const double true_depth = full.presses[0].depth_at_target_mm;
  EXPECT_NEAR(a.points[0].depth_at_target_mm, true_depth, 0.1 * true_depth);
  EXPECT_FALSE(a.points[1].depth_extrapolated);
  EXPECT_TRUE(std::isnan(a.points[2].depth_at_target_mm));  // 3.5 N short: no number
  EXPECT_TRUE(a.points[2].press.flags & kPressTooSoft);
}

// Issue 9: the elastic depth does not depend on how fast the operator loads or how hard he
// presses; the depth on the loading curve at the target does (the viscous term).
TEST(Analysis, ElasticDepthIsIndependentOfLoadingSpeedAndPeakForce) {
  auto session = [](double load_s, double lambda_ratio, double peak_n) {
    syn::Options o;
    o.seed = 21;
    o.cols = 4;
    o.rows = 3;
    o.shape = syn::Shape::None;
    o.tissue_cv = 0.0;
    o.load_s_min = o.load_s_max = load_s;
    o.lambda_ratio = lambda_ratio;
    o.peak_override_n.assign(12, peak_n);
    return syn::generate(o);
  };
  auto means = [](const PalpationAnalysis& a, double& elastic, double& at_target) {
    elastic = at_target = 0;
    int n = 0;
    for (const auto& p : a.points) {
      if (!p.used()) continue;
      elastic += p.elastic_depth_mm;
      at_target += p.depth_at_target_mm;
      ++n;
    }
    elastic /= n;
    at_target /= n;
    return n;
  };
  const auto slow = session(3.0, 0.04, 6.8);   // slow, little damping, peaks short of 8 N
  const auto fast = session(2.0, 0.10, 9.8);   // fast (the range: 2-3 s), strongly damped, peaks well above
  double e_slow, t_slow, e_fast, t_fast;
  ASSERT_EQ(means(run(slow), e_slow, t_slow), 12);
  ASSERT_EQ(means(run(fast), e_fast, t_fast), 12);
  const double truth = std::pow(8.0 / slow.presses[0].k, 1.0 / slow.presses[0].n);  // F = K x^n at 8 N
  RecordProperty("elastic_slow_fast_truth_mm", std::to_string(e_slow) + " " + std::to_string(e_fast) + " " + std::to_string(truth));
  RecordProperty("at_target_slow_fast_mm", std::to_string(t_slow) + " " + std::to_string(t_fast));
  EXPECT_NEAR(e_fast / e_slow, 1.0, 0.03);
  // Both a few percent short of the truth: the fitted contact lies a little after the touch
  // (the first fraction of a millimetre is within the force noise), the same for every press.
  EXPECT_NEAR(e_slow, truth, 0.08 * truth);
  EXPECT_NEAR(e_fast, truth, 0.08 * truth);
  EXPECT_LT(t_fast / t_slow, 0.92);  // the old feature: the fast presses look stiffer
}

TEST(Analysis, ElasticDepthAtCarriesAPointAlongThePowerLaw) {
  // F = 0.25 x^1.5 through (9 mm, 6.75 N): at 8 N x = 9 (8 / 6.75)^(1/1.5).
  EXPECT_NEAR(elastic_depth_at(9.0, 6.75, 8.0, 1.5), 9.0 * std::pow(8.0 / 6.75, 1.0 / 1.5), 1e-12);
  EXPECT_DOUBLE_EQ(elastic_depth_at(9.0, 8.0, 8.0, 1.5), 9.0);
  EXPECT_TRUE(std::isnan(elastic_depth_at(9.0, 0.0, 8.0, 1.5)));
  EXPECT_TRUE(std::isnan(elastic_depth_at(-1.0, 5.0, 8.0, 1.5)));
}
