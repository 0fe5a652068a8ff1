#include "surface/motion_predictor.h"

#include <core/numbers.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace palpation::surface {

namespace {
using numbers::kTwoPi;
bool positive(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace

Result<BmflcKalman> BmflcKalman::create(const BmflcOptions& o) {
  using R = Result<BmflcKalman>;
  if (!positive(o.frame_rate_hz)) return R::failure("BMFLC: the frame rate must be positive");
  if (!positive(o.measurement_variance_px2) || !(o.process_variance >= 0.0) || !std::isfinite(o.process_variance) ||
      !positive(o.initial_variance))
    return R::failure("BMFLC: R and P0 must be positive, Q non-negative");
  std::vector<double> f = o.frequencies_hz;
  if (f.empty()) {
    if (o.divisions < 0) return R::failure("BMFLC: the band needs 0 or more divisions");
    if (!positive(o.band_low_hz) || !std::isfinite(o.band_high_hz) || o.band_high_hz < o.band_low_hz)
      return R::failure("BMFLC: the band must satisfy 0 < low <= high");
    if (o.divisions == 0) {
      f.push_back(o.band_low_hz);
    } else {
      // Evenly spaced over the band, both ends included (eq. 3.2: f0 + r / P).
      const double step = (o.band_high_hz - o.band_low_hz) / o.divisions;
      for (int r = 0; r <= o.divisions; ++r) f.push_back(o.band_low_hz + r * step);
    }
  }
  const double nyquist = o.frame_rate_hz / 2.0;
  for (double v : f) {
    if (!positive(v)) return R::failure("BMFLC: frequencies must be positive");
    if (v >= nyquist)
      return R::failure("BMFLC: " + numbers::format_general(v) + " Hz is at or above the Nyquist limit " +
                        numbers::format_general(nyquist) + " Hz of " + numbers::format_general(o.frame_rate_hz) +
                        " frames/s");
  }
  return BmflcKalman(o, std::move(f));
}

BmflcKalman::BmflcKalman(const BmflcOptions& options, std::vector<double> frequencies)
    : options_(options), frequencies_hz_(std::move(frequencies)) {
  const int n = 4 * static_cast<int>(frequencies_hz_.size());
  weights_ = Eigen::VectorXd::Zero(n);
  covariance_ = Eigen::MatrixXd::Identity(n, n) * options_.initial_variance;
  m_ = Eigen::MatrixXd::Zero(2, n);
}

// eq. 3.6: row 0 holds sin/cos of every frequency for x, row 1 the same for y.
void BmflcKalman::measurement_matrix(long long n, Eigen::MatrixXd& m) const {
  const int f = static_cast<int>(frequencies_hz_.size());
  m.setZero(2, 4 * f);
  const double t_s = static_cast<double>(n) / options_.frame_rate_hz;
  for (int r = 0; r < f; ++r) {
    const double w = kTwoPi * frequencies_hz_[static_cast<std::size_t>(r)] * t_s;
    const double s = std::sin(w), c = std::cos(w);
    m(0, 2 * r) = s;
    m(0, 2 * r + 1) = c;
    m(1, 2 * f + 2 * r) = s;
    m(1, 2 * f + 2 * r + 1) = c;
  }
}

// eq. 3.12-3.13 (F = I; Q added per eq. 3.7 unless add_process_noise is false).
cv::Vec2d BmflcKalman::predict() {
  if (!predicted_) {
    if (options_.add_process_noise) covariance_.diagonal().array() += options_.process_variance;
    predicted_ = true;
  }
  measurement_matrix(n_, m_);
  const Eigen::Vector2d d = m_ * weights_;
  return {d(0), d(1)};
}

// eq. 3.14-3.17.
cv::Vec2d BmflcKalman::correct(const cv::Vec2d& measured) {
  const cv::Vec2d predicted = predict();
  const Eigen::Vector2d e(measured[0] - predicted[0], measured[1] - predicted[1]);             // eq. 3.14
  const Eigen::MatrixXd pmt = covariance_ * m_.transpose();                                    // P~ M^T
  Eigen::Matrix2d s = m_ * pmt;
  s.diagonal().array() += options_.measurement_variance_px2;
  const Eigen::MatrixXd k = pmt * s.inverse();                                                 // eq. 3.15
  weights_ += k * e;                                                                           // eq. 3.16
  covariance_ -= k * (m_ * covariance_);                                                       // eq. 3.17
  covariance_ = 0.5 * (covariance_ + covariance_.transpose());  // keep it symmetric against round-off
  ++n_;
  predicted_ = false;
  return {e(0), e(1)};
}

void BmflcKalman::skip() {
  predict();
  ++n_;
  predicted_ = false;
}

cv::Vec2d BmflcKalman::predicted_next_displacement() const {
  // F = I: the next sample's a priori weights are the current ones.
  Eigen::MatrixXd m;
  measurement_matrix(n_, m);
  const Eigen::Vector2d d = m * weights_;
  return {d(0), d(1)};
}

ConstantVelocityKalman::ConstantVelocityKalman(const ConstantVelocityOptions& options) : options_(options) {
  const double dt = 1.0 / options_.frame_rate_hz;
  transition_(0, 2) = dt;
  transition_(1, 3) = dt;
  // Discrete white-noise acceleration model per axis.
  const double q = options_.acceleration_variance_px2_s4;
  for (int a = 0; a < 2; ++a) {
    process_(a, a) = q * dt * dt * dt * dt / 4.0;
    process_(a, a + 2) = process_(a + 2, a) = q * dt * dt * dt / 2.0;
    process_(a + 2, a + 2) = q * dt * dt;
  }
}

void ConstantVelocityKalman::reset(const cv::Point2d& p) {
  state_ << p.x, p.y, 0.0, 0.0;
  covariance_ = Eigen::Matrix4d::Zero();
  covariance_(0, 0) = covariance_(1, 1) = options_.measurement_variance_px2;
  covariance_(2, 2) = covariance_(3, 3) = options_.initial_velocity_variance;
  initialised_ = true;
  predicted_ = false;
}

cv::Point2d ConstantVelocityKalman::predict() {
  if (!predicted_) {
    state_ = transition_ * state_;
    covariance_ = transition_ * covariance_ * transition_.transpose() + process_;
    predicted_ = true;
  }
  return {state_(0), state_(1)};
}

void ConstantVelocityKalman::correct(const cv::Point2d& p) {
  if (!initialised_) {
    reset(p);
    return;
  }
  predict();
  Eigen::Matrix<double, 2, 4> h = Eigen::Matrix<double, 2, 4>::Zero();
  h(0, 0) = h(1, 1) = 1.0;
  const Eigen::Vector2d e(p.x - state_(0), p.y - state_(1));
  Eigen::Matrix2d s = h * covariance_ * h.transpose();
  s.diagonal().array() += options_.measurement_variance_px2;
  const Eigen::Matrix<double, 4, 2> k = covariance_ * h.transpose() * s.inverse();
  state_ += k * e;
  covariance_ = (Eigen::Matrix4d::Identity() - k * h) * covariance_;
  predicted_ = false;
}

void ConstantVelocityKalman::skip() {
  if (!initialised_) return;
  predict();
  predicted_ = false;
}

cv::Point2d ConstantVelocityKalman::predicted_next_position() const {
  if (predicted_) return {state_(0), state_(1)};
  const Eigen::Vector4d next = transition_ * state_;
  return {next(0), next(1)};
}

double nrmse(const std::vector<double>& predicted, const std::vector<double>& measured) {
  const std::size_t n = std::min(predicted.size(), measured.size());
  double sum = 0.0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(predicted[i]) || !std::isfinite(measured[i])) continue;
    const double e = predicted[i] - measured[i];
    sum += e * e;
    lo = std::min(lo, measured[i]);
    hi = std::max(hi, measured[i]);
    ++count;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (count < 2 || !(hi > lo)) return nan;
  return std::sqrt(sum / static_cast<double>(count)) / (hi - lo);
}

}  // namespace palpation::surface
