#pragma once
// Force model of the FBG-sensorized needle driver (thesis 2.2.1.1.2): four FBG peaks
// around the shaft. A lateral force bends the shaft and shifts the peaks differentially;
// temperature shifts all four together (common mode). The model removes the common mode
// and maps the remaining shifts to (fx, fy) through a 2x4 calibration matrix fitted by
// least squares against a reference force sensor (thesis fig. 2.22: ATI Gamma).

#include <core/result.h>
#include <hal/types.h>

#include <Eigen/Core>
#include <array>
#include <vector>

namespace palpation::hal {

struct FbgCalibration {
  std::array<double, 4> rest_wavelength_nm{1535.0, 1540.0, 1545.0, 1550.0};  // unloaded peaks at the reference temperature
  Eigen::Matrix<double, 2, 4> matrix_n_per_nm = Eigen::Matrix<double, 2, 4>::Zero();  // differential shift -> force
};

// Common-mode-free shifts: delta_i - mean(delta).
Eigen::Vector4d differential_shifts_nm(const std::array<double, 4>& wavelength_nm, const FbgCalibration& cal);

// Force vector from one set of peaks; fills fx, fy, f and force_valid on `sample`.
void apply_force_model(const FbgCalibration& cal, ForceSample& sample);

struct ForceCalibrationPoint {
  std::array<double, 4> wavelength_nm{};
  double ref_fx_n = 0.0;
  double ref_fy_n = 0.0;
};

struct ForceCalibrationFit {
  FbgCalibration calibration;
  double rmse_n = 0.0;   // residual of the reference force
  int points = 0;
};

// Least-squares fit of the calibration matrix from paired peaks and reference forces.
// Needs at least 6 points spanning both force axes.
Result<ForceCalibrationFit> fit_force_calibration(const std::array<double, 4>& rest_wavelength_nm,
                                                  const std::vector<ForceCalibrationPoint>& points);

// Tare (tool in air): the mean of the next `samples` wavelength readings becomes the
// calibration's rest wavelengths, so the force reads zero there. One per interrogator backend;
// not thread-safe (its owner locks).
class WavelengthTare {
 public:
  void start(int samples);  // 1..100000 (clamped); restarts a tare in progress
  bool pending() const { return wanted_ > 0; }
  // One reading; true when it completed the average (cal's rest wavelengths are then set).
  bool add(const std::array<double, 4>& wavelength_nm, FbgCalibration& cal);

 private:
  int wanted_ = 0, total_ = 0;
  std::array<double, 4> sum_{};
};

}  // namespace palpation::hal
