// The capture session on two emulated V4L2 grabbers (the real V4L2 backend over the emulated
// kernel, in real time) and the simulated force: the right grabber is unplugged for a second; the left eye and the force go on, the unplug is reported once, and the right eye comes
// back by itself. (The QCoreApplication comes from capture_session_test.cpp's environment.)
#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>

#include <QCoreApplication>
#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace palpation::acquisition {
namespace {

TEST(V4l2Capture, OneEyeUnpluggedTheOtherEyeAndTheForceGoOn) {
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  sel.camera_left = "v4l2-emulator:fps=30";
  sel.camera_right = "v4l2-emulator:fps=30,unplug=0.4,replug=1.4";
  auto clock = std::make_shared<MonotonicClock>();
  auto rig = make_rig_devices(sel, clock);
  ASSERT_TRUE(rig) << rig.error();
  ASSERT_TRUE(rig->devices.force);

  struct Seen {
    std::mutex m;
    std::vector<double> pair_times;
    std::vector<double> force_times;
    std::vector<std::pair<CaptureThread, QString>> statuses;
  };
  auto seen = std::make_shared<Seen>();
  CaptureSession session(std::move(rig->devices), clock);
  QObject::connect(&session, &CaptureSession::pairReady, &session, [seen](const hal::StereoPair& p) {
    std::lock_guard<std::mutex> l(seen->m);
    seen->pair_times.push_back(p.time_s());
  }, Qt::DirectConnection);
  QObject::connect(&session, &CaptureSession::forceSamples, &session, [seen](const std::vector<hal::ForceSample>& v) {
    std::lock_guard<std::mutex> l(seen->m);
    for (const auto& s : v) seen->force_times.push_back(s.time_s);
  }, Qt::DirectConnection);
  QObject::connect(&session, &CaptureSession::deviceStatusChanged, &session, [seen](CaptureThread t, const QString& m) {
    std::lock_guard<std::mutex> l(seen->m);
    seen->statuses.emplace_back(t, m);
  }, Qt::DirectConnection);

  const double t0 = clock->now_s();
  session.start_capturing();
  bool left_alive_in_gap = false, right_alive_in_gap = false;
  while (clock->now_s() - t0 < 2.2) {
    QCoreApplication::processEvents();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const double t = clock->now_s() - t0;
    if (t > 0.8 && t < 1.2) {
      left_alive_in_gap = session.state(CaptureThread::Left) != ThreadState::Terminated;
      right_alive_in_gap = session.state(CaptureThread::Right) != ThreadState::Terminated;
    }
  }
  session.stop_capturing();
  const CaptureCounters c = session.counters();

  std::lock_guard<std::mutex> l(seen->m);
  EXPECT_TRUE(left_alive_in_gap);
  EXPECT_TRUE(right_alive_in_gap);  // the right thread waits for its grabber rather than ending
  int unplug_reports = 0, right_recovered = 0;
  for (const auto& [t, m] : seen->statuses) {
    if (t == CaptureThread::Right && m.contains("unplugged")) ++unplug_reports;
    if (t == CaptureThread::Right && m.isEmpty() && unplug_reports > 0) ++right_recovered;
    if (t == CaptureThread::Left) {
      EXPECT_FALSE(m.contains("unplugged")) << m.toStdString();
    }
  }
  EXPECT_EQ(unplug_reports, 1);
  EXPECT_EQ(right_recovered, 1);
  // Force went on through the gap; pairs stopped in it and came back after the replug.
  auto count_in = [](const std::vector<double>& v, double a, double b) {
    return std::count_if(v.begin(), v.end(), [&](double x) { return x >= a && x < b; });
  };
  // (The script runs from the grabber's first open, a little after t0.)
  EXPECT_GT(count_in(seen->force_times, t0 + 0.8, t0 + 1.3), 400);
  EXPECT_EQ(count_in(seen->pair_times, t0 + 0.8, t0 + 1.3), 0);
  EXPECT_GE(count_in(seen->pair_times, t0 + 1.5, t0 + 2.2), 3);
  EXPECT_GE(count_in(seen->pair_times, t0 + 0.0, t0 + 0.4), 3);
  EXPECT_GE(c.dropped_right, 20);  // the second away shows as the right eye's dropped frames
}

}  // namespace
}  // namespace palpation::acquisition
