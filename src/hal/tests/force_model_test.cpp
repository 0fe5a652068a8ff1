// FBG force model: common-mode removal, calibration matrix, invalid input, least-squares fit.
#include <hal/force_model.h>

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

using namespace palpation::hal;

namespace {

// A plausible sensitivity: gratings at ~0/90/180/270 deg, ~30 pm/N.
Eigen::Matrix<double, 4, 2> sensitivity() {
  Eigen::Matrix<double, 4, 2> a;
  const double ang[4] = {0.02, 1.60, 3.10, 4.70}, g[4] = {0.031, 0.034, 0.029, 0.033};
  for (int i = 0; i < 4; ++i) a.row(i) << g[i] * std::cos(ang[i]), g[i] * std::sin(ang[i]);
  return a;
}

FbgCalibration exact_calibration() {
  FbgCalibration cal;
  const Eigen::Matrix4d d = Eigen::Matrix4d::Identity() - Eigen::Matrix4d::Constant(0.25);
  const Eigen::Matrix<double, 4, 2> da = d * sensitivity();
  cal.matrix_n_per_nm = (da.transpose() * da).inverse() * da.transpose();
  return cal;
}

std::array<double, 4> peaks(const FbgCalibration& cal, double fx, double fy, double common_nm) {
  const Eigen::Vector4d s = sensitivity() * Eigen::Vector2d(fx, fy);
  std::array<double, 4> w{};
  for (int i = 0; i < 4; ++i) w[static_cast<std::size_t>(i)] = cal.rest_wavelength_nm[static_cast<std::size_t>(i)] + s[i] + common_nm;
  return w;
}

}  // namespace

TEST(ForceModel, DifferentialShiftsRemoveTheCommonMode) {
  const FbgCalibration cal = exact_calibration();
  const auto a = differential_shifts_nm(peaks(cal, 2.0, -1.0, 0.0), cal);
  const auto b = differential_shifts_nm(peaks(cal, 2.0, -1.0, 0.0123), cal);
  EXPECT_NEAR(a.sum(), 0.0, 1e-12);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-11);
}

TEST(ForceModel, WavelengthsToForceRecoversTheForceDespiteTemperature) {
  const FbgCalibration cal = exact_calibration();
  for (const auto& [fx, fy, common] : {std::tuple{0.0, 0.0, 0.0}, std::tuple{6.5, 4.5, 0.004}, std::tuple{-3.0, 7.0, -0.02}}) {
    ForceSample s;
    s.wavelength_nm = peaks(cal, fx, fy, common);
    apply_force_model(cal, s);
    ASSERT_TRUE(s.force_valid);
    EXPECT_NEAR(s.fx_n, fx, 1e-8);
    EXPECT_NEAR(s.fy_n, fy, 1e-8);
    EXPECT_NEAR(s.f_n, std::hypot(fx, fy), 1e-8);
  }
  // A pure common-mode shift (temperature) maps to no force at all.
  const Eigen::Vector4d raw_shift = Eigen::Vector4d::Constant(0.02);
  EXPECT_NEAR((cal.matrix_n_per_nm * raw_shift).norm(), 0.0, 1e-9);
}

TEST(ForceModel, NonFiniteOrLostPeakGivesNaNNotZero) {
  const FbgCalibration cal = exact_calibration();
  for (double bad : {std::nan(""), static_cast<double>(INFINITY), 0.0, -1.0}) {
    ForceSample s;
    s.wavelength_nm = peaks(cal, 3.0, 1.0, 0.0);
    s.wavelength_nm[2] = bad;
    s.fx_n = s.fy_n = s.f_n = 0.0;
    s.force_valid = true;
    apply_force_model(cal, s);
    EXPECT_FALSE(s.force_valid) << bad;
    EXPECT_TRUE(std::isnan(s.fx_n));
    EXPECT_TRUE(std::isnan(s.fy_n));
    EXPECT_TRUE(std::isnan(s.f_n));
  }
  FbgCalibration broken = cal;
  broken.matrix_n_per_nm(0, 0) = std::nan("");
  ForceSample s;
  s.wavelength_nm = peaks(cal, 3.0, 1.0, 0.0);
  apply_force_model(broken, s);
  EXPECT_FALSE(s.force_valid);
  EXPECT_TRUE(std::isnan(s.f_n));
}

TEST(ForceModel, FitRecoversTheMatrixFromSyntheticPoints) {
  const FbgCalibration truth = exact_calibration();
  std::vector<ForceCalibrationPoint> pts;
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> f(-8.0, 8.0), tc(-0.01, 0.01);
  for (int i = 0; i < 40; ++i) {
    ForceCalibrationPoint p;
    p.ref_fx_n = f(gen);
    p.ref_fy_n = f(gen);
    p.wavelength_nm = peaks(truth, p.ref_fx_n, p.ref_fy_n, tc(gen));  // temperature varies during the calibration
    pts.push_back(p);
  }
  auto fit = fit_force_calibration(truth.rest_wavelength_nm, pts);
  ASSERT_TRUE(fit.ok()) << fit.error();
  EXPECT_EQ(fit->points, 40);
  EXPECT_LT(fit->rmse_n, 1e-8);
  EXPECT_LT((fit->calibration.matrix_n_per_nm - truth.matrix_n_per_nm).cwiseAbs().maxCoeff(), 1e-6);

  // With 1 pm wavelength noise the residual is the noise-equivalent force, and the fit still predicts.
  std::normal_distribution<double> noise(0.0, 0.001);
  for (auto& p : pts) {
    for (auto& w : p.wavelength_nm) w += noise(gen);
  }
  fit = fit_force_calibration(truth.rest_wavelength_nm, pts);
  ASSERT_TRUE(fit.ok());
  EXPECT_GT(fit->rmse_n, 0.005);
  EXPECT_LT(fit->rmse_n, 0.1);
  ForceSample s;
  s.wavelength_nm = peaks(truth, 5.0, -2.0, 0.0);
  apply_force_model(fit->calibration, s);
  EXPECT_NEAR(s.fx_n, 5.0, 0.1);
  EXPECT_NEAR(s.fy_n, -2.0, 0.1);
}

TEST(ForceModel, FitRejectsTooFewOrDegeneratePoints) {
  const FbgCalibration truth = exact_calibration();
  std::vector<ForceCalibrationPoint> pts;
  for (int i = 0; i < 5; ++i) {
    ForceCalibrationPoint p;
    p.ref_fx_n = i;
    p.ref_fy_n = 5 - i;
    p.wavelength_nm = peaks(truth, p.ref_fx_n, p.ref_fy_n, 0.0);
    pts.push_back(p);
  }
  auto fit = fit_force_calibration(truth.rest_wavelength_nm, pts);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().find("at least 6"), std::string::npos);

  // Forces only along x: fy is unobservable.
  std::vector<ForceCalibrationPoint> line;
  for (int i = 0; i < 10; ++i) {
    ForceCalibrationPoint p;
    p.ref_fx_n = i - 4.5;
    p.ref_fy_n = 0.0;
    p.wavelength_nm = peaks(truth, p.ref_fx_n, 0.0, 0.0);
    line.push_back(p);
  }
  fit = fit_force_calibration(truth.rest_wavelength_nm, line);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().find("rank"), std::string::npos);

  // Peaks that never move (e.g. a disconnected fibre) while the reference varies.
  std::vector<ForceCalibrationPoint> flat;
  for (int i = 0; i < 10; ++i) {
    ForceCalibrationPoint p;
    p.ref_fx_n = i;
    p.ref_fy_n = (i * 7) % 5;
    p.wavelength_nm = truth.rest_wavelength_nm;
    flat.push_back(p);
  }
  fit = fit_force_calibration(truth.rest_wavelength_nm, flat);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().find("rank"), std::string::npos);

  // A NaN anywhere is named.
  std::vector<ForceCalibrationPoint> nan_pts = line;
  nan_pts[3].ref_fy_n = std::nan("");
  nan_pts[5].ref_fy_n = 1.0;
  fit = fit_force_calibration(truth.rest_wavelength_nm, nan_pts);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.error().find("point 3"), std::string::npos);
}
