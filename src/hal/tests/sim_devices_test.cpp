// SimCamera / SimForceSensor paced by a ManualClock: indices, timestamps, drops, looping,
// timeouts, and no force sample lost between reads.
#include <hal/sim/sim_devices.h>

#include <core/clock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <random>
#include <thread>

using namespace palpation;
using namespace palpation::hal;
using namespace palpation::hal::sim;

namespace {

std::shared_ptr<const SimRig> short_rig() {
  static auto rig = [] {
    SimRigOptions o;
    o.seconds = 3.0;
    auto r = SimRig::create(o);
    EXPECT_TRUE(r.ok());
    return r.value();
  }();
  return rig;
}

}  // namespace

TEST(SimCamera, FramesFollowTheClock) {
  auto clock = std::make_shared<ManualClock>(0.0);
  SimCamera cam(short_rig(), SourceId::Left, clock);
  EXPECT_FALSE(cam.grab(0.01).ok());  // not open
  ASSERT_TRUE(cam.open().ok());
  EXPECT_EQ(cam.info().name, "sim:left");
  EXPECT_EQ(cam.info().width, 640);
  EXPECT_DOUBLE_EQ(cam.info().fps, 30.0);

  auto f = cam.grab(0.1);
  ASSERT_TRUE(f.ok()) << f.error();
  EXPECT_EQ(f->index, 0);
  EXPECT_DOUBLE_EQ(f->time_s, 0.0);
  EXPECT_EQ(f->source, SourceId::Left);
  EXPECT_EQ(f->image.size(), cv::Size(640, 480));

  // The same frame is never delivered twice: with the clock standing still, grab times out.
  const auto t0 = std::chrono::steady_clock::now();
  auto again = cam.grab(0.05);
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.error().find("timeout"), std::string::npos);
  EXPECT_GE(waited, 0.045);
  EXPECT_LT(waited, 1.0);

  clock->set_s(1.0 / 30.0);
  f = cam.grab(0.1);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->index, 1);
  // A slow consumer: frames 2 and 3 are skipped (dropped), the newest one is delivered.
  clock->set_s(4.5 / 30.0);
  f = cam.grab(0.1);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->index, 4);
  EXPECT_DOUBLE_EQ(f->time_s, 4.0 / 30.0);
  cv::Mat expected;
  short_rig()->render_eye(4, SourceId::Left, expected);
  EXPECT_EQ(cv::norm(f->image, expected, cv::NORM_INF), 0.0);
  cam.close();
  EXPECT_FALSE(cam.is_open());
}

TEST(SimCamera, GrabWaitsForTheNextFrameWhileTheClockMoves) {
  auto clock = std::make_shared<ManualClock>(0.0);
  SimCamera cam(short_rig(), SourceId::Right, clock);
  ASSERT_TRUE(cam.open().ok());
  ASSERT_TRUE(cam.grab(0.1).ok());
  std::thread mover([clock] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    clock->set_s(1.0 / 30.0);
  });
  auto f = cam.grab(2.0);
  mover.join();
  ASSERT_TRUE(f.ok()) << f.error();
  EXPECT_EQ(f->index, 1);
}

TEST(SimCamera, TheRunLoops) {
  const auto rig = short_rig();
  auto clock = std::make_shared<ManualClock>((rig->frame_count() + 2) / 30.0);
  SimCamera cam(rig, SourceId::Right, clock);
  ASSERT_TRUE(cam.open().ok());
  auto f = cam.grab(0.1);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->index, rig->frame_count() + 2);  // device counter keeps counting
  cv::Mat expected;
  rig->render_eye(2, SourceId::Right, expected);
  EXPECT_EQ(cv::norm(f->image, expected, cv::NORM_INF), 0.0);
}

TEST(SimForceSensor, EverySampleExactlyOnce) {
  const auto rig = short_rig();
  auto clock = std::make_shared<ManualClock>(0.0);
  SimForceSensor fs(rig, clock);
  EXPECT_FALSE(fs.read(0.01).ok());
  ASSERT_TRUE(fs.open().ok());
  EXPECT_EQ(fs.info().name, "sim");
  EXPECT_DOUBLE_EQ(fs.info().rate_hz, 1000.0);
  auto r = fs.read(0.1);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ(r->front().serial, 0u);

  auto none = fs.read(0.03);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().find("timeout"), std::string::npos);

  clock->set_s(0.0105);
  r = fs.read(0.1);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->size(), 10u);
  EXPECT_EQ(r->front().serial, 1u);
  EXPECT_EQ(r->back().serial, 10u);
  EXPECT_DOUBLE_EQ(r->back().time_s, 0.010);

  // Irregular reads over more than one loop of the run: serials contiguous, none lost.
  std::mt19937 gen(5);
  std::uniform_real_distribution<double> step(0.001, 0.08);
  std::uint64_t expect = 11;
  double t = 0.0105;
  while (t < rig->duration_s() + 0.5) {
    t += step(gen);
    clock->set_s(t);
    r = fs.read(0.1);
    ASSERT_TRUE(r.ok());
    for (const auto& s : *r) {
      ASSERT_EQ(s.serial, expect);
      EXPECT_NEAR(s.time_s, s.serial / 1000.0, 1e-12);
      ++expect;
    }
  }
  // Nothing newer than the clock (the devices allow 1 us of slack for nanosecond clocks).
  EXPECT_EQ(expect, static_cast<std::uint64_t>(std::floor((t + 1e-6) * 1000.0)) + 1);
  // After a loop the force repeats the run's (the cameras loop too).
  const auto loop = static_cast<std::uint64_t>(std::llround(rig->duration_s() * 1000.0));
  EXPECT_EQ(r->back().wavelength_nm, rig->force_sample(r->back().serial % loop).wavelength_nm);
}

TEST(SimCamera, TwoCamerasOnTwoThreadsSeeTheSamePixelsAsOneThread) {
  // The acquisition layer runs one grabber thread per eye on one rig: the first frames build
  // the textures concurrently (call_once) and later ones share them.
  SimRigOptions o;
  o.seconds = 2.0;
  const auto rig = SimRig::create(o).value();
  std::vector<cv::Mat> left(2), right(2);
  std::thread a([&] {
    for (int k = 0; k < 2; ++k) rig->render_eye(k * 3, SourceId::Left, left[static_cast<std::size_t>(k)]);
  });
  std::thread b([&] {
    for (int k = 0; k < 2; ++k) rig->render_eye(k * 3, SourceId::Right, right[static_cast<std::size_t>(k)]);
  });
  a.join();
  b.join();
  for (int k = 0; k < 2; ++k) {
    cv::Mat l, r;
    rig->render(k * 3, l, r);
    EXPECT_EQ(cv::norm(l, left[static_cast<std::size_t>(k)], cv::NORM_INF), 0.0) << k;
    EXPECT_EQ(cv::norm(r, right[static_cast<std::size_t>(k)], cv::NORM_INF), 0.0) << k;
  }
}
