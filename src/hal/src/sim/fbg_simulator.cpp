#include "sim/fbg_simulator.h"

#include "sim/counter_rng.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace palpation::hal::sim {

FbgSimulator::FbgSimulator(std::uint64_t seed, double run_seconds, double force_noise_n)
    : noise_key_(stream_key(seed, RngStream::ForceNoise)),
      run_seconds_(std::max(1.0, run_seconds)),
      drift_phase_(2.0 * M_PI * uniform01(stream_key(seed, RngStream::Drift))) {
  // Gratings nominally at 0, 90, 180, 270 deg around the shaft, ~32 pm/N; small fixed
  // per-rig deviations of angle and gain, as a hand-built tool would have.
  const double angle_deg[4] = {1.5, 92.0, 177.5, 271.0};
  const double gain_nm_per_n[4] = {0.0320, 0.0338, 0.0305, 0.0329};
  for (int i = 0; i < 4; ++i) {
    const double a = angle_deg[i] * M_PI / 180.0;
    sensitivity_(i, 0) = gain_nm_per_n[i] * std::cos(a);
    sensitivity_(i, 1) = gain_nm_per_n[i] * std::sin(a);
  }
  // Differential operator D = I - 11^T / 4; the calibration is pinv(D A): C D A = I, C 1 = 0.
  const Eigen::Matrix4d d = Eigen::Matrix4d::Identity() - Eigen::Matrix4d::Constant(0.25);
  const Eigen::Matrix<double, 4, 2> da = d * sensitivity_;
  calibration_.matrix_n_per_nm = (da.transpose() * da).inverse() * da.transpose();
  // Per-axis force noise = sigma_wl * sqrt(mean diag(C C^T)): pick sigma_wl to match force_noise_n.
  const Eigen::Matrix2d cct = calibration_.matrix_n_per_nm * calibration_.matrix_n_per_nm.transpose();
  noise_nm_ = std::max(0.0, force_noise_n) / std::sqrt(0.5 * cct.trace());
}

double FbgSimulator::common_mode_nm(double t_s) const {
  // 2 pm slow oscillation (room / body temperature) plus a 3 pm warm-up ramp over the run.
  return 0.002 * std::sin(2.0 * M_PI * t_s / 47.0 + drift_phase_) + 0.003 * std::min(1.0, t_s / run_seconds_);
}

Eigen::Vector2d FbgSimulator::lateral_force_n(double contact_force_n) const {
  const double r = kRollDeg * M_PI / 180.0;
  return {contact_force_n * std::cos(r), contact_force_n * std::sin(r)};
}

ForceSample FbgSimulator::sample(std::uint64_t serial, double time_s, double contact_force_n) const {
  return sample_lateral(serial, time_s, lateral_force_n(contact_force_n));
}

ForceSample FbgSimulator::sample_lateral(std::uint64_t serial, double time_s, const Eigen::Vector2d& lateral) const {
  ForceSample s;
  s.time_s = time_s;
  s.serial = serial;
  const Eigen::Vector4d shift = sensitivity_ * lateral;
  const double common = common_mode_nm(time_s);
  for (int i = 0; i < 4; ++i) {
    const double noise = noise_nm_ * standard_normal(hash_key(noise_key_, serial, static_cast<std::uint64_t>(i)));
    s.wavelength_nm[static_cast<std::size_t>(i)] =
        calibration_.rest_wavelength_nm[static_cast<std::size_t>(i)] + shift[i] + common + noise;
  }
  apply_force_model(calibration_, s);
  return s;
}

}  // namespace palpation::hal::sim
