// Force samples of the simulated rig: timing and serials, FBG wavelengths through the rig's
// calibration, noise level, temperature drift compensation, determinism.
#include <hal/force_model.h>
#include <hal/sim/sim_rig.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace palpation::hal;
using namespace palpation::hal::sim;

namespace {

std::shared_ptr<const SimRig> rig_with(double force_noise_n, double seconds = 12.0) {
  SimRigOptions o;
  o.seconds = seconds;
  o.force_noise_n = force_noise_n;
  auto r = SimRig::create(o);
  EXPECT_TRUE(r.ok());
  return r.value();
}

}  // namespace

TEST(SimForce, SamplesAtTheRateWithSerialsFromZero) {
  const auto rig = rig_with(0.02);
  const auto s = rig->force_samples(0.0, 0.5);
  ASSERT_EQ(s.size(), 500u);
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(s[i].serial, i);
    EXPECT_DOUBLE_EQ(s[i].time_s, i / 1000.0);
  }
  // [t0, t1): consecutive windows tile the stream without gaps or repeats.
  const auto a = rig->force_samples(0.2, 0.2505), b = rig->force_samples(0.2505, 0.31);
  ASSERT_FALSE(a.empty());
  ASSERT_FALSE(b.empty());
  EXPECT_EQ(a.front().serial, 200u);
  EXPECT_EQ(a.back().serial + 1, b.front().serial);
  EXPECT_EQ(b.back().serial, 309u);
  // Same serial, same sample, however it was requested.
  EXPECT_EQ(a[17].wavelength_nm, s[217].wavelength_nm);
  EXPECT_EQ(rig->force_sample(217).wavelength_nm, s[217].wavelength_nm);
  EXPECT_TRUE(rig->force_samples(0.3, 0.3).empty());
}

TEST(SimForce, WavelengthsThroughTheCalibrationGiveTheTrueForce) {
  const auto rig = rig_with(0.02);
  const auto p = rig->presses().at(0);
  const auto s = rig->force_samples(p.t_contact_s - 0.5, p.t_release_s + 0.5);
  double sum2 = 0;
  for (const auto& x : s) {
    ASSERT_TRUE(x.force_valid);
    // The sample carries wavelengths and the force derived from them by the rig's calibration.
    ForceSample again = x;
    apply_force_model(rig->fbg_calibration(), again);
    EXPECT_DOUBLE_EQ(again.fx_n, x.fx_n);
    EXPECT_DOUBLE_EQ(again.fy_n, x.fy_n);
    const cv::Vec2d f = rig->true_lateral_force_n(x.time_s);
    sum2 += (x.fx_n - f[0]) * (x.fx_n - f[0]) + (x.fy_n - f[1]) * (x.fy_n - f[1]);
    EXPECT_NEAR(std::hypot(f[0], f[1]), rig->tool_truth(x.time_s).force_n, 1e-9);
  }
  const double per_axis_sd = std::sqrt(sum2 / (2.0 * s.size()));
  EXPECT_NEAR(per_axis_sd, 0.02, 0.003);  // noise equivalent to force_noise_n
  // The peak reads the target within the noise.
  double peak = 0;
  for (const auto& x : s) peak = std::max(peak, x.f_n);
  EXPECT_NEAR(peak, p.peak_force_n, 0.1);
}

TEST(SimForce, TemperatureDriftMovesPeaksButNotTheForce) {
  const auto rig = rig_with(0.0, 20.0);
  // Before the first contact and long after: no force, but the common mode has drifted.
  const ForceSample a = rig->force_sample(100), b = rig->force_sample(19900);
  ASSERT_EQ(rig->tool_truth(0.1).force_n, 0.0);
  ASSERT_EQ(rig->tool_truth(19.9).force_n, 0.0);
  double mean_a = 0, mean_b = 0;
  for (int i = 0; i < 4; ++i) {
    mean_a += a.wavelength_nm[static_cast<std::size_t>(i)] / 4;
    mean_b += b.wavelength_nm[static_cast<std::size_t>(i)] / 4;
  }
  EXPECT_GT(std::abs(mean_b - mean_a), 0.001);  // > 1 pm of drift
  EXPECT_LT(std::abs(mean_b - mean_a), 0.01);   // but only a few pm
  EXPECT_NEAR(a.f_n, 0.0, 1e-6);
  EXPECT_NEAR(b.f_n, 0.0, 1e-6);
  // Differential sensitivity in the tens of pm/N.
  const auto p = rig->presses().at(0);
  const ForceSample pk = rig->force_sample(static_cast<std::uint64_t>(std::llround(p.t_peak_s * 1000)));
  const auto d = differential_shifts_nm(pk.wavelength_nm, rig->fbg_calibration());
  const double pm_per_n = 1000.0 * d.cwiseAbs().maxCoeff() / pk.f_n;
  EXPECT_GT(pm_per_n, 10.0);
  EXPECT_LT(pm_per_n, 100.0);
}
