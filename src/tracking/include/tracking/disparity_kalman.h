#pragma once
// Kalman filter of Algorithm 1: fuses the apparent disparity (phase correlation of the left
// and right templates) and the observed disparity (x_l - x_r of the NCC matches) with equal
// weights (thesis 2.3.1.3.6), and predicts the left position for the next search windows.
// State [x_l, y, d, vx, vy, vd] (px, px/s), constant velocity with white-noise acceleration.

#include <Eigen/Core>

#include <limits>

namespace palpation::tracking {

struct DisparityKalmanOptions {
  double position_sigma_px = 0.1;       // NCC subpixel position noise (x_l and y measurements)
  double disparity_sigma_px = 0.1;      // noise of each disparity measurement (equal weights)
  // Noise of the apparent (phase-correlation) disparity when it differs from the observed
  // one's; NaN: disparity_sigma_px (the thesis's equal weights).
  double apparent_disparity_sigma_px = std::numeric_limits<double>::quiet_NaN();
  double position_accel_px_s2 = 3000.0; // white-noise acceleration of the image position
  double disparity_accel_px_s2 = 300.0; // of the disparity (depth changes more slowly than x, y)
  double initial_velocity_sigma_px_s = 50.0;
};

struct DisparityMeasurement {
  double x_left = 0.0;
  double y = 0.0;
  double disparity_observed = 0.0;
  double disparity_apparent = 0.0;
  bool has_apparent = true;   // false when phase correlation gave no usable peak
};

struct DisparityState {
  double x_left = 0.0, y = 0.0, disparity = 0.0;
  double vx = 0.0, vy = 0.0, vd = 0.0;
  double disparity_sigma_px = 0.0;  // posterior standard deviation of d
};

class DisparityKalman {
 public:
  explicit DisparityKalman(const DisparityKalmanOptions& options = {}) : options_(options) {}
  // Starts at this state, moving at (vx, vy, vd) px/s (with initial_velocity_sigma_px_s).
  void reset(double x_left, double y, double disparity, double vx = 0.0, double vy = 0.0, double vd = 0.0);
  bool initialised() const { return initialised_; }
  // Time update by dt_s; returns the prior (the centre of the next search windows).
  DisparityState predict(double dt_s);
  // Measurement update; returns the posterior.
  DisparityState correct(const DisparityMeasurement& m);
  DisparityState state() const;

 private:
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  DisparityKalmanOptions options_;
  Vec6 x_ = Vec6::Zero();
  Mat6 p_ = Mat6::Identity();
  bool initialised_ = false;
};

}  // namespace palpation::tracking
