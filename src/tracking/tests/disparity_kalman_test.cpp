#include "tracking/disparity_kalman.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <random>

namespace palpation::tracking {
namespace {

// Two independent noisy disparity measurements of a slowly moving target: the fused
// estimate has a smaller error variance than either measurement alone.
TEST(DisparityKalman, FusionReducesDisparityVariance) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.15);
  DisparityKalman kf;
  const double dt = 1.0 / 30.0;
  double sq_obs = 0, sq_app = 0, sq_fused = 0;
  int n = 0;
  for (int k = 0; k < 600; ++k) {
    const double t = k * dt;
    const double d = 70.0 + 5.0 * std::sin(2 * M_PI * 0.25 * t);  // ~ depth swing of a press
    const double x = 300 + 20 * std::sin(2 * M_PI * 0.2 * t);
    const double y = 240.0;
    DisparityMeasurement m{x + noise(rng), y + noise(rng), d + noise(rng), d + noise(rng), true};
    if (k == 0) {
      kf.reset(m.x_left, m.y, m.disparity_observed);
      continue;
    }
    kf.predict(dt);
    const DisparityState s = kf.correct(m);
    if (k < 30) continue;  // settle
    sq_obs += std::pow(m.disparity_observed - d, 2);
    sq_app += std::pow(m.disparity_apparent - d, 2);
    sq_fused += std::pow(s.disparity - d, 2);
    ++n;
  }
  const double rms_obs = std::sqrt(sq_obs / n), rms_app = std::sqrt(sq_app / n), rms_fused = std::sqrt(sq_fused / n);
  // Averaging two equal-variance measurements alone gives 1/sqrt(2); the motion model adds more.
  EXPECT_LT(rms_fused, 0.75 * std::min(rms_obs, rms_app)) << rms_obs << " " << rms_app << " " << rms_fused;
}

TEST(DisparityKalman, PredictsConstantVelocityMotion) {
  DisparityKalman kf;
  const double dt = 1.0 / 30.0;
  kf.reset(100, 50, 60);
  DisparityState prior;
  for (int k = 1; k <= 60; ++k) {
    prior = kf.predict(dt);
    kf.correct({100 + 90 * k * dt, 50 - 30 * k * dt, 60 + 3 * k * dt, 60 + 3 * k * dt, true});
  }
  prior = kf.predict(dt);
  EXPECT_NEAR(prior.x_left, 100 + 90 * 61 * dt, 0.05);
  EXPECT_NEAR(prior.y, 50 - 30 * 61 * dt, 0.05);
  EXPECT_NEAR(prior.disparity, 60 + 3 * 61 * dt, 0.01);
  EXPECT_NEAR(prior.vx, 90, 1.0);
}

TEST(DisparityKalman, MissingApparentDisparityUsesTheObservedOne) {
  DisparityKalman kf;
  kf.reset(0, 0, 50);
  for (int k = 0; k < 30; ++k) {
    kf.predict(1.0 / 30);
    kf.correct({0, 0, 52, 999.0, false});  // the apparent value must be ignored
  }
  EXPECT_NEAR(kf.state().disparity, 52, 0.05);
}

// A reacquisition found twice in a row starts moving (ToolTipTracker::adopt_candidate): the
// first prediction is already a frame along, not at the last position.
TEST(DisparityKalman, ResetWithAVelocityPredictsAlongIt) {
  DisparityKalman kf;
  kf.reset(100, 50, 70, 300, -150, 6);
  const DisparityState prior = kf.predict(1.0 / 30);
  EXPECT_NEAR(prior.x_left, 110, 1e-9);
  EXPECT_NEAR(prior.y, 45, 1e-9);
  EXPECT_NEAR(prior.disparity, 70.2, 1e-9);
  kf.reset(100, 50, 70);  // at rest again
  EXPECT_NEAR(kf.predict(1.0 / 30).x_left, 100, 1e-9);
}

}  // namespace
}  // namespace palpation::tracking
