#include "synthetic_palpation.h"

#include <stiffness/analysis.h>

#include <gtest/gtest.h>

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

TEST(Analysis, PrintRecovery) {
  for (double noise : {0.0, 0.05}) {
    syn::Options o;
    o.seed = 2;
    o.force_noise_n = noise;
    o.position_noise_mm = 0.0;
    o.pixel_noise_px = 0;
    const auto s = syn::generate(o);
    const auto a = run(s);
    double ek = 0, en = 0, el = 0;
    for (std::size_t i = 0; i < a.points.size(); ++i) {
      const auto& p = a.points[i];
      ek = std::max(ek, rel(p.hc.k, s.presses[i].k));
      en = std::max(en, rel(p.hc.n, s.presses[i].n));
      el = std::max(el, rel(p.hc.lambda, s.presses[i].lambda));
      if (i < 3) std::printf("  K %.4f/%.4f n %.3f/%.3f l %.4f/%.4f off %.3f rmse %.3f it %d %s dmax %.3f/%.3f\n", p.hc.k, s.presses[i].k, p.hc.n,
                  s.presses[i].n, p.hc.lambda, s.presses[i].lambda, p.hc.contact_offset_mm, p.hc.rmse_n, p.hc.iterations,
                  to_string(p.hc.status), p.d_max_mm, s.presses[i].d_max_mm);
    }
    std::printf("noise %.2f: max rel err K %.3f n %.3f lambda %.3f; %s\n", noise, ek, en, el, a.message.c_str());
  }
}
