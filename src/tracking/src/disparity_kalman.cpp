#include "tracking/disparity_kalman.h"

#include <Eigen/Dense>

#include <cmath>

namespace palpation::tracking {

void DisparityKalman::reset(double x_left, double y, double disparity, double vx, double vy, double vd) {
  x_ << x_left, y, disparity, vx, vy, vd;
  p_.setZero();
  const double sp = options_.position_sigma_px, sd = options_.disparity_sigma_px, sv = options_.initial_velocity_sigma_px_s;
  p_.diagonal() << sp * sp, sp * sp, sd * sd, sv * sv, sv * sv, sv * sv;
  initialised_ = true;
}

DisparityState DisparityKalman::state() const {
  DisparityState s;
  s.x_left = x_(0);
  s.y = x_(1);
  s.disparity = x_(2);
  s.vx = x_(3);
  s.vy = x_(4);
  s.vd = x_(5);
  s.disparity_sigma_px = std::sqrt(p_(2, 2));
  return s;
}

DisparityState DisparityKalman::predict(double dt_s) {
  Mat6 f = Mat6::Identity();
  f(0, 3) = f(1, 4) = f(2, 5) = dt_s;
  // Discrete white-noise acceleration per axis: q [dt^3/3 dt^2/2; dt^2/2 dt].
  Mat6 q = Mat6::Zero();
  const double qa[3] = {options_.position_accel_px_s2, options_.position_accel_px_s2, options_.disparity_accel_px_s2};
  for (int i = 0; i < 3; ++i) {
    const double a2 = qa[i] * qa[i];
    q(i, i) = a2 * dt_s * dt_s * dt_s / 3.0;
    q(i, i + 3) = q(i + 3, i) = a2 * dt_s * dt_s / 2.0;
    q(i + 3, i + 3) = a2 * dt_s;
  }
  x_ = f * x_;
  p_ = f * p_ * f.transpose() + q;
  return state();
}

DisparityState DisparityKalman::correct(const DisparityMeasurement& m) {
  // z = [x_l, y, d_observed, d_apparent]; both disparities observe the same state d with the
  // same variance (equal weights in the measurement equation).
  Eigen::Matrix<double, 4, 6> h = Eigen::Matrix<double, 4, 6>::Zero();
  h(0, 0) = h(1, 1) = h(2, 2) = h(3, 2) = 1.0;
  Eigen::Vector4d z(m.x_left, m.y, m.disparity_observed, m.disparity_apparent);
  Eigen::Matrix4d r = Eigen::Matrix4d::Zero();
  const double sp = options_.position_sigma_px, sd = options_.disparity_sigma_px;
  const double sa = std::isnan(options_.apparent_disparity_sigma_px) ? sd : options_.apparent_disparity_sigma_px;
  r.diagonal() << sp * sp, sp * sp, sd * sd, sa * sa;
  if (!m.has_apparent) {
    // No apparent disparity: an infinitely noisy measurement, i.e. zero gain on that row.
    h.row(3).setZero();
    z(3) = 0.0;
    r(3, 3) = 1.0;
  }
  const Eigen::Vector4d innovation = z - h * x_;
  const Eigen::Matrix4d s = h * p_ * h.transpose() + r;
  const Eigen::Matrix<double, 6, 4> k = p_ * h.transpose() * s.inverse();
  x_ += k * innovation;
  p_ = (Mat6::Identity() - k * h) * p_;
  p_ = 0.5 * (p_ + p_.transpose());
  return state();
}

}  // namespace palpation::tracking
