#pragma once
// Force calibration of the FBG tool against a reference force sensor (thesis fig. 2.22: an ATI
// Gamma under the phantom), `palpation force-calibrate` (docs/force.md):
//  1. the two recordings are aligned in time: the offset between their clocks (up to
//     +/- max_offset_s) is the one whose least-squares fit of the reference force from the
//     common-mode-free shifts leaves the smallest residual (10 ms grid, 1 ms grid, parabola);
//     convention t_fbg = t_reference + offset_s;
//  2. the 2x4 matrix and the rest wavelengths are fitted by least squares on the first part of
//     the overlap (chronologically); the last holdout_fraction is held out;
//  3. RMSE, max error and R^2 per axis on the held-out part.
// Also the calibration file: OpenCV FileStorage YAML with rest_wavelength_nm (1x4) and
// matrix_n_per_nm (2x4).

#include <core/result.h>
#include <hal/force_model.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace palpation::hal {

struct FbgRecording {  // time_s, wl1_nm..wl4_nm of a session's force.csv
  std::vector<double> time_s;
  std::vector<std::array<double, 4>> wavelength_nm;
};
struct ReferenceRecording {  // time_s, fx_n, fy_n of the reference sensor
  std::vector<double> time_s;
  std::vector<double> fx_n;
  std::vector<double> fy_n;
};

// CSV text with a header line naming the columns (others are ignored; any order). Rows with an
// empty or non-finite wavelength (a lost peak) are skipped and counted in `skipped`; a row that
// does not parse, or a time that goes backwards, is an error naming `name` and the line.
// At most max_rows rows (an error beyond).
Result<FbgRecording> parse_fbg_csv(const std::string& text, const std::string& name, int* skipped = nullptr,
                                   std::size_t max_rows = 50'000'000);
Result<ReferenceRecording> parse_reference_csv(const std::string& text, const std::string& name, int* skipped = nullptr,
                                               std::size_t max_rows = 50'000'000);

struct ForceCalibrationOptions {
  double max_offset_s = 1.0;
  double coarse_step_s = 0.01;
  double fine_step_s = 0.001;        // around the coarse best (+/-2 coarse steps), then a parabola
  double holdout_fraction = 0.25;
  std::size_t coarse_points = 1000;  // reference samples used per coarse offset (evenly strided); 4x that on the fine grid
};

struct AxisError {
  double rmse_n = 0.0;
  double max_error_n = 0.0;
  double r2 = 0.0;
};

struct ForceCalibrationReport {
  FbgCalibration calibration;
  double offset_s = 0.0;
  AxisError fx, fy;        // on the held-out part
  double train_rmse_n = 0.0;
  int train_points = 0;
  int test_points = 0;
};

Result<ForceCalibrationReport> calibrate_force(const FbgRecording& fbg, const ReferenceRecording& reference,
                                               const ForceCalibrationOptions& options = {});

Status save_fbg_calibration(const std::string& path, const FbgCalibration& calibration);
Result<FbgCalibration> load_fbg_calibration(const std::string& path);

}  // namespace palpation::hal
