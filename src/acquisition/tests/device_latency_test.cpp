// A device's configured latency moves its timestamps back and changes nothing else; a replay
// refuses one (its times are what was recorded); the options parse in milliseconds.
#include <acquisition/device_factory.h>
#include <acquisition/device_latency.h>

#include "fake_devices.h"

#include <gtest/gtest.h>

namespace palpation::acquisition {
namespace {

using testing::FakeCamera;
using testing::FakeCameraScript;
using testing::FakeForceScript;
using testing::FakeForceSensor;

TEST(DeviceLatency, MovesFrameAndSampleTimesBackAndNothingElse) {
  auto script = std::make_shared<FakeCameraScript>();
  script->push({7, 2.000});
  auto camera = with_latency(std::make_unique<FakeCamera>(script, "fake:left"), 0.040);
  ASSERT_TRUE(camera->open());
  auto frame = camera->grab(0.1);
  ASSERT_TRUE(frame) << frame.error();
  EXPECT_DOUBLE_EQ(frame->time_s, 1.960);
  EXPECT_EQ(frame->index, 7);
  EXPECT_EQ(camera->info().name, "fake:left");

  auto fscript = std::make_shared<FakeForceScript>();
  fscript->push(testing::force_batch(10, 3, 5.0));
  auto sensor = with_latency(std::make_unique<FakeForceSensor>(fscript), -0.025);  // a clock behind the host's
  ASSERT_TRUE(sensor->open());
  auto samples = sensor->read(0.1);
  ASSERT_TRUE(samples) << samples.error();
  ASSERT_EQ(samples->size(), 3u);
  EXPECT_DOUBLE_EQ((*samples)[0].time_s, 5.025);
  EXPECT_DOUBLE_EQ((*samples)[2].time_s, 5.027);
  EXPECT_EQ((*samples)[2].serial, 12u);
  EXPECT_DOUBLE_EQ((*samples)[2].f_n, 0.012);

  // No latency: the device itself, not a wrapper.
  auto* raw = new FakeCamera(script, "fake:right");
  auto same = with_latency(std::unique_ptr<hal::CameraDevice>(raw), 0.0);
  EXPECT_EQ(same.get(), raw);
}

TEST(DeviceLatency, TheRigSaysItAndAReplayRefusesIt) {
  auto clock = std::make_shared<MonotonicClock>();
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  sel.latency_force_s = 0.030;
  auto rig = make_rig_devices(sel, clock);
  ASSERT_TRUE(rig) << rig.error();
  EXPECT_NE(rig->description.find("force 30 ms"), std::string::npos) << rig->description;

  sel.camera_left = sel.camera_right = sel.force = ::testing::TempDir();  // a folder: a replay
  auto replay = make_rig_devices(sel, clock);
  ASSERT_FALSE(replay);
  EXPECT_NE(replay.error().find("device latency"), std::string::npos) << replay.error();
}

}  // namespace
}  // namespace palpation::acquisition
