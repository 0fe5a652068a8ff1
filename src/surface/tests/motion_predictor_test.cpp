// BMFLC Kalman (thesis eq. 3.3-3.17) and the constant-velocity baseline on synthetic motion.
#include <core/numbers.h>
#include <surface/motion_predictor.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

using namespace palpation::surface;

namespace {
using palpation::numbers::kPi;

// Position of a point moving like a lung (breathing 0.25 Hz with its harmonic, heart 1.6 Hz), px.
cv::Point2d lung_like(double t) {
  const double resp = (1 - std::cos(2 * kPi * 0.25 * t)) / 2 + 0.12 * std::sin(4 * kPi * 0.25 * t + 0.7);
  const double card = std::sin(2 * kPi * 1.6 * t + 0.3);
  return {25.0 * resp + 4.0 * card, 35.0 * resp + 5.0 * card};
}

struct Errors {
  double bmflc_x, bmflc_y, cv_x, cv_y;
};

// Runs both predictors on positions sampled at fps with Gaussian noise; NRMSE of the predicted
// inter-frame displacement after a warm-up.
Errors run(double fps, double seconds, double noise_px, int warm_up) {
  BmflcOptions bo;
  bo.frame_rate_hz = fps;
  auto b = BmflcKalman::create(bo);
  EXPECT_TRUE(b.ok());
  ConstantVelocityOptions co;
  co.frame_rate_hz = fps;
  ConstantVelocityKalman cvk(co);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<double> pbx, pby, pcx, pcy, mx, my;
  cv::Point2d prev;
  const int n = static_cast<int>(seconds * fps);
  for (int k = 0; k < n; ++k) {
    const cv::Point2d p = lung_like(k / fps) + cv::Point2d(noise(rng), noise(rng));
    if (k == 0) {
      cvk.reset(p);
      prev = p;
      continue;
    }
    const cv::Vec2d pb = b->predicted_next_displacement();
    const cv::Point2d pc = cvk.predicted_next_position() - prev;
    const cv::Point2d d = p - prev;
    if (k > warm_up) {
      pbx.push_back(pb[0]), pby.push_back(pb[1]);
      pcx.push_back(pc.x), pcy.push_back(pc.y);
      mx.push_back(d.x), my.push_back(d.y);
    }
    b->correct(cv::Vec2d(d.x, d.y));
    cvk.correct(p);
    prev = p;
  }
  return {nrmse(pbx, mx), nrmse(pby, my), nrmse(pcx, mx), nrmse(pcy, my)};
}
}  // namespace

TEST(Bmflc, ThesisFrequenciesAndStateSize) {
  auto b = BmflcKalman::create({});
  ASSERT_TRUE(b.ok()) << b.error();
  ASSERT_EQ(b->frequencies_hz().size(), 5u);
  const double expected[] = {0.16, 0.58, 1.00, 1.42, 1.83};
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(b->frequencies_hz()[static_cast<std::size_t>(i)], expected[i], 0.005);
  EXPECT_EQ(b->state_size(), 20);
}

TEST(Bmflc, RefusesFrequenciesAtOrAboveNyquist) {
  BmflcOptions o;
  o.frame_rate_hz = 3.0;  // Nyquist 1.5 Hz < 1.83 Hz
  auto b = BmflcKalman::create(o);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().find("Nyquist"), std::string::npos) << b.error();
  o.frame_rate_hz = 30.0;
  o.frequencies_hz = {0.2, 15.0};
  EXPECT_FALSE(BmflcKalman::create(o).ok());
  o.frequencies_hz = {0.2, -1.0};
  EXPECT_FALSE(BmflcKalman::create(o).ok());
  o.frequencies_hz.clear();
  o.band_high_hz = 0.1;  // below low
  EXPECT_FALSE(BmflcKalman::create(o).ok());
  o.band_high_hz = 1.83;
  o.divisions = 4;
  auto band = BmflcKalman::create(o);
  ASSERT_TRUE(band.ok());
  EXPECT_EQ(band->frequencies_hz().size(), 5u);
  EXPECT_NEAR(band->frequencies_hz()[4], 1.83, 1e-12);
  o.frame_rate_hz = 3.6;  // Nyquist 1.8 Hz: the band's top is above it
  EXPECT_FALSE(BmflcKalman::create(o).ok());
  o = BmflcOptions{};
  o.measurement_variance_px2 = 0.0;
  EXPECT_FALSE(BmflcKalman::create(o).ok());
}

TEST(Bmflc, LearnsASignalOnItsFrequenciesExactly) {
  // d(n) built from the model's own frequencies: the weights converge and the prediction error
  // vanishes (eq. 3.5 holds with lambda = 0).
  BmflcOptions o;
  o.frame_rate_hz = 30.0;
  auto b = BmflcKalman::create(o);
  ASSERT_TRUE(b.ok());
  const auto& f = b->frequencies_hz();
  double last_error = 1e9;
  for (int k = 0; k < 600; ++k) {
    const double t = k / 30.0;
    const double dx = 0.8 * std::sin(2 * kPi * f[0] * t) + 0.3 * std::cos(2 * kPi * f[3] * t);
    const double dy = -0.5 * std::cos(2 * kPi * f[1] * t) + 0.2 * std::sin(2 * kPi * f[4] * t);
    const cv::Vec2d pred = b->predicted_next_displacement();
    if (k > 500) last_error = std::max(std::abs(pred[0] - dx), std::abs(pred[1] - dy));
    b->correct(cv::Vec2d(dx, dy));
  }
  EXPECT_LT(last_error, 0.01);
  EXPECT_NEAR(b->weights()(0), 0.8, 0.05);       // a_11
  EXPECT_NEAR(b->weights()(10 + 3), -0.5, 0.05); // b_22 (y, second frequency, cosine)
}

TEST(Bmflc, PredictsLungLikeMotionBetterThanConstantVelocity) {
  const Errors e = run(30.0, 20.0, 0.05, 60);
  std::printf("synthetic lung-like motion, 30 fps, 0.05 px noise: NRMSE BMFLC x %.4f y %.4f, CV x %.4f y %.4f\n",
              e.bmflc_x, e.bmflc_y, e.cv_x, e.cv_y);
  EXPECT_LT(e.bmflc_x, e.cv_x);
  EXPECT_LT(e.bmflc_y, e.cv_y);
  EXPECT_LT(e.bmflc_x, 0.1);
  EXPECT_LT(e.bmflc_y, 0.1);
}

TEST(ConstantVelocity, FollowsAConstantVelocityExactly) {
  ConstantVelocityKalman k;
  for (int i = 0; i < 60; ++i) k.correct(cv::Point2d(2.0 * i, -1.0 * i));
  const cv::Point2d next = k.predicted_next_position();
  EXPECT_NEAR(next.x, 120.0, 0.05);
  EXPECT_NEAR(next.y, -60.0, 0.05);
  EXPECT_NEAR(k.velocity_px_s()[0], 60.0, 1.0);
}

TEST(Nrmse, RangeNormalisedAndNanSafe) {
  EXPECT_NEAR(nrmse({1, 2, 3}, {1, 2, 3}), 0.0, 1e-12);
  EXPECT_NEAR(nrmse({1, 1}, {0, 2}), 0.5, 1e-12);  // RMSE 1, range 2
  EXPECT_TRUE(std::isnan(nrmse({1}, {1})));
  EXPECT_TRUE(std::isnan(nrmse({1, 2}, {3, 3})));
  EXPECT_NEAR(nrmse({1, NAN, 1}, {0, 5, 2}), 0.5, 1e-12);
}
