#pragma once
// Inter-frame motion predictors of a tracked surface point (thesis 3.3.2-3.3.3):
//  - BmflcKalman: the band-limited multiple Fourier linear combiner whose 4F weights (sine and
//    cosine at F frequencies, for x and y) are the state of a random-walk Kalman filter
//    (eq. 3.3-3.17). It models d(n), the displacement between consecutive frames.
//  - ConstantVelocityKalman: the usual [x y vx vy] Kalman filter on positions, the baseline
//    the issue asks to report beside it.
// Both are small pure state machines: no images, no threads.

#include <core/result.h>

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include <vector>

namespace palpation::surface {

struct BmflcOptions {
  // The model's frequencies (thesis 3.3.3, eq. 3.3: 0.16, 0.58, 1.00, 1.42, 1.83 Hz: the band
  // from respiration to the heart in four divisions, as printed).
  std::vector<double> frequencies_hz = {0.16, 0.58, 1.00, 1.42, 1.83};
  // With frequencies_hz empty: the band [low, high] in `divisions` equal steps (divisions + 1
  // frequencies, both ends included; eq. 3.2's f0 + r / P).
  double band_low_hz = 0.16;
  double band_high_hz = 1.83;
  int divisions = 4;
  double frame_rate_hz = 30.0;
  double measurement_variance_px2 = 0.01;  // R = r I2 (eq. 3.11)
  double process_variance = 0.1;           // Q = q I(4F) (eq. 3.11)
  double initial_variance = 1.0;           // P(0) = p0 I: no prior knowledge of the weights
  // The thesis prints P~(n) = F P(n-1) F^T (eq. 3.13) without Q, although its random walk
  // (eq. 3.7, 3.9) adds mu ~ N(0, Q) each step; true (default) adds Q as eq. 3.7 says.
  bool add_process_noise = true;
};

class BmflcKalman {
 public:
  // Refuses an empty band, non-positive or non-finite numbers and any frequency at or above
  // the Nyquist limit frame_rate_hz / 2 (it would alias onto a lower one).
  static Result<BmflcKalman> create(const BmflcOptions& options);

  const BmflcOptions& options() const { return options_; }
  const std::vector<double>& frequencies_hz() const { return frequencies_hz_; }
  int state_size() const { return static_cast<int>(weights_.size()); }
  // Sample index n of the next measurement (0 before the first).
  long long sample() const { return n_; }

  // A priori step for sample n (eq. 3.12-3.13); returns the predicted d(n) = M(n) A~(n).
  cv::Vec2d predict();
  // Correction with the measured inter-frame displacement d(n), px (eq. 3.14-3.17); calls
  // predict() first when it was not called for this sample. Returns the innovation e(n).
  cv::Vec2d correct(const cv::Vec2d& measured_displacement_px);
  // Skips sample n without a measurement (a lost frame): the a priori state is kept.
  void skip();
  // Predicted displacement of the next sample, M(n+1) A(n), without changing the state.
  cv::Vec2d predicted_next_displacement() const;
  // The weights A(n) in eq. 3.8's order: a_11, b_11, ..., a_1F, b_1F, a_21, b_21, ..., b_2F.
  const Eigen::VectorXd& weights() const { return weights_; }
  const Eigen::MatrixXd& covariance() const { return covariance_; }

 private:
  explicit BmflcKalman(const BmflcOptions& options, std::vector<double> frequencies);
  // Measurement matrix M(n) of eq. 3.6 (2 x 4F).
  void measurement_matrix(long long n, Eigen::MatrixXd& m) const;

  BmflcOptions options_;
  std::vector<double> frequencies_hz_;
  Eigen::VectorXd weights_;
  Eigen::MatrixXd covariance_;
  Eigen::MatrixXd m_;  // M(n) of the last predict()
  long long n_ = 0;
  bool predicted_ = false;
};

struct ConstantVelocityOptions {
  double frame_rate_hz = 30.0;
  double measurement_variance_px2 = 0.01;     // same R as the BMFLC's
  // White-acceleration process noise, (px/s^2)^2. Chosen to give the baseline its best case,
  // not a strawman: on the unit test's lung-like motion (35 px breathing, 5 px heart at
  // 1.6 Hz, 30 fps) a sweep 4e2 .. 1e8 gave NRMSE 0.40 (4e2), 0.090 (4e4), 0.057 (1e6, best),
  // 0.084 (1e8); docs/surface.md.
  double acceleration_variance_px2_s4 = 1e6;
  double initial_velocity_variance = 1e4;     // (px/s)^2: unknown at the start
};

class ConstantVelocityKalman {
 public:
  explicit ConstantVelocityKalman(const ConstantVelocityOptions& options = {});
  const ConstantVelocityOptions& options() const { return options_; }
  bool initialised() const { return initialised_; }
  // First measured position.
  void reset(const cv::Point2d& position_px);
  // A priori step to the next frame; returns the predicted position.
  cv::Point2d predict();
  // Correction with the measured position (predict() first if not done for this frame).
  void correct(const cv::Point2d& position_px);
  // A frame without a measurement (lost): the a priori state is kept.
  void skip();
  // Position predicted for the next frame from the current state (no change).
  cv::Point2d predicted_next_position() const;
  cv::Vec2d velocity_px_s() const { return {state_(2), state_(3)}; }

 private:
  ConstantVelocityOptions options_;
  Eigen::Vector4d state_ = Eigen::Vector4d::Zero();
  Eigen::Matrix4d covariance_ = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d transition_ = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d process_ = Eigen::Matrix4d::Zero();
  bool initialised_ = false;
  bool predicted_ = false;
};

// Normalised root-mean-square error of a prediction (thesis fig. 3.9, 3.11): RMSE of
// predicted - measured over the pairs where both are finite, divided by the range (max - min)
// of those measured values. NaN with fewer than two such pairs or a zero range.
double nrmse(const std::vector<double>& predicted, const std::vector<double>& measured);

}  // namespace palpation::surface
