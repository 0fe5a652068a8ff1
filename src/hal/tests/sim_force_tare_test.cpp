// SimForceSensor::tare: the mean wavelengths of the next samples become the rest wavelengths,
// so the reading there is subtracted from then on (the workstation's Tare on the simulated rig).
#include <hal/sim/sim_devices.h>

#include <gtest/gtest.h>

#include <cmath>

namespace palpation::hal::sim {
namespace {

TEST(SimForceTare, SubtractsTheReadingAtTheTare) {
  SimRigOptions o;
  o.seconds = 12.0;
  o.force_noise_n = 0.0;
  auto rig = SimRig::create(o);
  ASSERT_TRUE(rig.ok());
  auto clock = std::make_shared<ManualClock>(0.0);
  SimForceSensor sensor(*rig, clock);
  ASSERT_TRUE(sensor.supports_tare());
  ASSERT_TRUE(sensor.open());
  // Find a moment of contact (|f| > 1 N) in the rig's run, read up to there.
  double t_press = -1.0;
  for (double t = 0.0; t < 12.0 && t_press < 0; t += 0.01)
    if ((*rig)->force_samples(t, t + 0.001).front().f_n > 1.0) t_press = t;
  ASSERT_GT(t_press, 0.0);
  clock->set_s(t_press);
  auto before = sensor.read(0.01);
  ASSERT_TRUE(before) << before.error();
  const ForceSample at = before->back();
  ASSERT_GT(at.f_n, 1.0);
  ASSERT_TRUE(sensor.tare(1));  // the next sample becomes zero
  clock->advance_s(0.001);
  auto next = sensor.read(0.01);
  ASSERT_TRUE(next);
  EXPECT_NEAR(next->front().fx_n, 0.0, 1e-9);
  EXPECT_NEAR(next->front().fy_n, 0.0, 1e-9);
  // Later samples: the rig's force minus the force at the tare (the model is linear).
  const ForceSample at_tare = (*rig)->force_sample(next->front().serial);
  clock->advance_s(0.5);
  auto later = sensor.read(0.01);
  ASSERT_TRUE(later);
  const ForceSample truth = (*rig)->force_sample(later->back().serial);
  EXPECT_NEAR(later->back().fx_n, truth.fx_n - at_tare.fx_n, 1e-6);
  EXPECT_NEAR(later->back().fy_n, truth.fy_n - at_tare.fy_n, 1e-6);
  EXPECT_GT(std::abs(truth.fx_n - at_tare.fx_n) + std::abs(truth.fy_n - at_tare.fy_n), 1e-3);  // the force did change
}

}  // namespace
}  // namespace palpation::hal::sim
