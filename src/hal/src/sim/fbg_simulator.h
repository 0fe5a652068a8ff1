#pragma once
// The FBG-sensorized needle driver as the interrogator sees it (thesis 2.2.1.1.2): four peaks
// around the shaft at 90 deg; a lateral force bends the shaft and shifts them differentially,
// temperature shifts them together. The rig's sensitivity is fixed (not seeded), so its
// FbgCalibration is a property of the rig, like the stereo calibration.

#include <hal/force_model.h>
#include <hal/types.h>

#include <Eigen/Core>
#include <cstdint>

namespace palpation::hal::sim {

class FbgSimulator {
 public:
  FbgSimulator(std::uint64_t seed, double run_seconds, double force_noise_n);

  // What apply_force_model needs: rest peaks and the 2x4 matrix (pseudo-inverse of the
  // differential sensitivity, so the model is exact up to noise).
  const FbgCalibration& calibration() const { return calibration_; }
  // Peak shift per newton of lateral force (nm/N), one row per grating.
  const Eigen::Matrix<double, 4, 2>& sensitivity_nm_per_n() const { return sensitivity_; }
  double wavelength_noise_nm() const { return noise_nm_; }
  // Common-mode (temperature) shift at t: slow, a few pm over a run.
  double common_mode_nm(double t_s) const;
  // The contact force is the reaction along the phantom normal, perpendicular to the shaft;
  // in the tool's lateral sensing frame it points at a fixed roll angle.
  Eigen::Vector2d lateral_force_n(double contact_force_n) const;
  static constexpr double kRollDeg = 35.0;

  // One interrogator sample; noise is a pure function of (seed, serial, grating).
  ForceSample sample(std::uint64_t serial, double time_s, double contact_force_n) const;
  // The same for a given lateral force vector (fx, fy) in the sensing frame (calibration recordings).
  ForceSample sample_lateral(std::uint64_t serial, double time_s, const Eigen::Vector2d& lateral_force_n) const;

 private:
  std::uint64_t noise_key_;
  double run_seconds_;
  double drift_phase_;
  FbgCalibration calibration_;
  Eigen::Matrix<double, 4, 2> sensitivity_;
  double noise_nm_ = 0.0;
};

}  // namespace palpation::hal::sim
