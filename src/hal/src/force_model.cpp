// Force model of the FBG-sensorized needle driver (thesis 2.2.1.1.2).
#include <hal/force_model.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace palpation::hal {

namespace {

bool peaks_usable(const std::array<double, 4>& wavelength_nm) {
  for (double w : wavelength_nm) {
    // An interrogator reports a lost peak as 0 (or not at all): never turn it into a force.
    if (!std::isfinite(w) || w <= 0.0) return false;
  }
  return true;
}

void mark_invalid(ForceSample& sample) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  sample.fx_n = nan;
  sample.fy_n = nan;
  sample.f_n = nan;
  sample.force_valid = false;
}

}  // namespace

Eigen::Vector4d differential_shifts_nm(const std::array<double, 4>& wavelength_nm, const FbgCalibration& cal) {
  Eigen::Vector4d shift;
  for (int i = 0; i < 4; ++i) shift[i] = wavelength_nm[i] - cal.rest_wavelength_nm[i];
  // Temperature moves all four peaks together: removing the mean removes it (common mode).
  return shift.array() - shift.mean();
}

void apply_force_model(const FbgCalibration& cal, ForceSample& sample) {
  if (!peaks_usable(sample.wavelength_nm) || !cal.matrix_n_per_nm.allFinite()) {
    mark_invalid(sample);
    return;
  }
  const Eigen::Vector2d f = cal.matrix_n_per_nm * differential_shifts_nm(sample.wavelength_nm, cal);
  if (!f.allFinite()) {
    mark_invalid(sample);
    return;
  }
  sample.fx_n = f.x();
  sample.fy_n = f.y();
  sample.f_n = f.norm();
  sample.force_valid = true;
}

Result<ForceCalibrationFit> fit_force_calibration(const std::array<double, 4>& rest_wavelength_nm,
                                                  const std::vector<ForceCalibrationPoint>& points) {
  constexpr int kMinPoints = 6;
  if (static_cast<int>(points.size()) < kMinPoints) {
    return Result<ForceCalibrationFit>::failure("force calibration: need at least " + std::to_string(kMinPoints) +
                                                " points, got " + std::to_string(points.size()));
  }
  for (double w : rest_wavelength_nm) {
    if (!std::isfinite(w) || w <= 0.0) {
      return Result<ForceCalibrationFit>::failure("force calibration: rest wavelengths must be finite and positive");
    }
  }
  FbgCalibration cal;
  cal.rest_wavelength_nm = rest_wavelength_nm;

  const Eigen::Index n = static_cast<Eigen::Index>(points.size());
  Eigen::MatrixXd shifts(n, 4);  // one row of common-mode-free shifts per point
  Eigen::MatrixXd ref(n, 2);     // reference force (fx, fy) per point
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& p = points[static_cast<std::size_t>(i)];
    if (!peaks_usable(p.wavelength_nm) || !std::isfinite(p.ref_fx_n) || !std::isfinite(p.ref_fy_n)) {
      return Result<ForceCalibrationFit>::failure("force calibration: point " + std::to_string(i) +
                                                  " has a missing or non-finite value");
    }
    shifts.row(i) = differential_shifts_nm(p.wavelength_nm, cal).transpose();
    ref(i, 0) = p.ref_fx_n;
    ref(i, 1) = p.ref_fy_n;
  }

  // The reference forces must span both lateral axes, otherwise one row of the matrix is unobservable.
  Eigen::JacobiSVD<Eigen::MatrixXd> ref_svd(ref);
  const auto ref_sv = ref_svd.singularValues();
  if (ref_sv(0) <= 0.0 || ref_sv(1) < 1e-6 * ref_sv(0)) {
    return Result<ForceCalibrationFit>::failure("force calibration: reference forces do not span both axes (rank-deficient)");
  }
  // Shifts have zero sum by construction (rank <= 3); they need rank >= 2 to explain a 2-D force.
  // The threshold must be set before compute(): the decomposition itself depends on the rank.
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod;
  cod.setThreshold(1e-9);
  cod.compute(shifts);
  const double max_abs = shifts.cwiseAbs().maxCoeff();
  if (max_abs <= 0.0 || cod.rank() < 2) {
    return Result<ForceCalibrationFit>::failure("force calibration: wavelength shifts are rank-deficient (rank " +
                                                std::to_string(max_abs <= 0.0 ? 0 : static_cast<int>(cod.rank())) +
                                                " < 2)");
  }
  // Minimum-norm least squares: shifts * C^T = ref.
  const Eigen::MatrixXd ct = cod.solve(ref);  // 4 x 2
  cal.matrix_n_per_nm = ct.transpose();

  const Eigen::MatrixXd residual = shifts * ct - ref;
  ForceCalibrationFit fit;
  fit.calibration = cal;
  fit.points = static_cast<int>(n);
  fit.rmse_n = std::sqrt(residual.rowwise().squaredNorm().mean());
  if (!std::isfinite(fit.rmse_n) || !cal.matrix_n_per_nm.allFinite()) {
    return Result<ForceCalibrationFit>::failure("force calibration: least-squares solution is not finite");
  }
  return fit;
}

void WavelengthTare::start(int samples) {
  total_ = wanted_ = std::clamp(samples, 1, 100'000);
  sum_ = {};
}

bool WavelengthTare::add(const std::array<double, 4>& wavelength_nm, FbgCalibration& cal) {
  if (wanted_ <= 0) return false;
  for (std::size_t i = 0; i < 4; ++i) sum_[i] += wavelength_nm[i];
  if (--wanted_ > 0) return false;
  for (std::size_t i = 0; i < 4; ++i) cal.rest_wavelength_nm[i] = sum_[i] / total_;
  return true;
}

}  // namespace palpation::hal
