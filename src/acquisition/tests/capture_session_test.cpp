// The capture session with real threads and fake devices. Rounds are triggered by hand
// (timer off) on a ManualClock, so what each round sees is decided by the test; only the
// timer test and the stop test use wall time.
#include <acquisition/capture_session.h>

#include <QCoreApplication>
#include <QThread>
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <mutex>
#include <thread>

#include "fake_devices.h"

namespace palpation::acquisition {
namespace {

using namespace palpation::acquisition::testing;

class QtEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    static int argc = 1;
    static char name[] = "acquisition_tests";
    static char* argv[] = {name, nullptr};
    app_ = std::make_unique<QCoreApplication>(argc, argv);
  }
  void TearDown() override { app_.reset(); }

 private:
  std::unique_ptr<QCoreApplication> app_;
};
const auto* const kQtEnv = ::testing::AddGlobalTestEnvironment(new QtEnvironment);

bool wait_until(const std::function<bool()>& done, double timeout_s = 5.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    QCoreApplication::processEvents();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return done();
}

// Receives the session's signals directly in the emitting thread. The received data lives in a
// shared block that each connected lambda co-owns: QObject::disconnect does not wait for a call
// already running in a capture thread, so a Collector destroyed before its session (as when both
// are locals and the session is destroyed while capturing) must not leave that call writing into
// freed memory.
struct Collector {
  struct Received {
    std::mutex m;
    std::vector<hal::StereoPair> pairs;
    std::vector<hal::ForceSample> force;
    std::vector<std::pair<CaptureThread, ThreadState>> states;
    std::vector<std::pair<CaptureThread, QString>> statuses;
  };
  std::shared_ptr<Received> r = std::make_shared<Received>();
  std::vector<QMetaObject::Connection> connections;
  ~Collector() {
    for (auto& c : connections) QObject::disconnect(c);
  }

  explicit Collector(CaptureSession& s) {
    connections.push_back(QObject::connect(&s, &CaptureSession::pairReady, &s, [r = r](const hal::StereoPair& p) {
      std::lock_guard<std::mutex> l(r->m);
      r->pairs.push_back(p);
    }, Qt::DirectConnection));
    connections.push_back(QObject::connect(&s, &CaptureSession::forceSamples, &s, [r = r](const std::vector<hal::ForceSample>& v) {
      std::lock_guard<std::mutex> l(r->m);
      r->force.insert(r->force.end(), v.begin(), v.end());
    }, Qt::DirectConnection));
    connections.push_back(QObject::connect(&s, &CaptureSession::threadStateChanged, &s, [r = r](CaptureThread t, ThreadState st) {
      std::lock_guard<std::mutex> l(r->m);
      r->states.emplace_back(t, st);
    }, Qt::DirectConnection));
    connections.push_back(QObject::connect(&s, &CaptureSession::deviceStatusChanged, &s, [r = r](CaptureThread t, const QString& msg) {
      std::lock_guard<std::mutex> l(r->m);
      r->statuses.emplace_back(t, msg);
    }, Qt::DirectConnection));
  }
  std::size_t pair_count() {
    std::lock_guard<std::mutex> l(r->m);
    return r->pairs.size();
  }
  std::size_t force_count() {
    std::lock_guard<std::mutex> l(r->m);
    return r->force.size();
  }
  std::vector<ThreadState> states_of(CaptureThread t) {
    std::lock_guard<std::mutex> l(r->m);
    std::vector<ThreadState> v;
    for (auto& [w, st] : r->states)
      if (w == t) v.push_back(st);
    return v;
  }
  std::size_t status_count() {
    std::lock_guard<std::mutex> l(r->m);
    return r->statuses.size();
  }
};

struct Rig {
  std::shared_ptr<FakeCameraScript> left = std::make_shared<FakeCameraScript>();
  std::shared_ptr<FakeCameraScript> right = std::make_shared<FakeCameraScript>();
  std::shared_ptr<FakeForceScript> force = std::make_shared<FakeForceScript>();
  std::shared_ptr<ManualClock> clock = std::make_shared<ManualClock>(0.0);

  CaptureDevices devices(bool with_force = true) const {
    CaptureDevices d;
    d.left = std::make_unique<FakeCamera>(left, "fake:left");
    d.right = std::make_unique<FakeCamera>(right, "fake:right");
    if (with_force) d.force = std::make_unique<FakeForceSensor>(force);
    return d;
  }
};

CaptureOptions manual_rounds() {
  CaptureOptions o;
  o.timer_enabled = false;
  o.grab_timeout_s = 0.2;
  return o;
}

bool all_waiting(const CaptureSession& s, bool with_force = true) {
  return s.state(CaptureThread::Left) == ThreadState::Waiting && s.state(CaptureThread::Right) == ThreadState::Waiting &&
         (!with_force || s.state(CaptureThread::Force) == ThreadState::Waiting);
}

// Triggers one round at clock time t_s and waits until every thread is back waiting.
void round_at(Rig& rig, CaptureSession& s, double t_s, bool with_force = true) {
  rig.clock->set_s(t_s);
  const int l = rig.left->grabs_done.load(), r = rig.right->grabs_done.load(), f = rig.force->reads_done.load();
  s.trigger_round();
  ASSERT_TRUE(wait_until([&] {
    return rig.left->grabs_done.load() > l && rig.right->grabs_done.load() > r &&
           (!with_force || rig.force->reads_done.load() > f) && all_waiting(s, with_force);
  }));
}

TEST(CaptureSession, StatesFollowStartAndStop) {
  Rig rig;
  CaptureSession s(rig.devices(), rig.clock, manual_rounds());
  Collector c(s);
  for (auto t : {CaptureThread::Left, CaptureThread::Right, CaptureThread::Force})
    EXPECT_EQ(s.state(t), ThreadState::Initialised) << to_string(t);
  EXPECT_FALSE(s.is_capturing());
  s.start_capturing();
  EXPECT_TRUE(s.is_capturing());
  ASSERT_TRUE(wait_until([&] { return all_waiting(s); }));
  round_at(rig, s, 0.01);
  s.stop_capturing();
  EXPECT_FALSE(s.is_capturing());
  for (auto t : {CaptureThread::Left, CaptureThread::Right, CaptureThread::Force}) {
    EXPECT_EQ(s.state(t), ThreadState::Terminated) << to_string(t);
    auto seq = c.states_of(t);
    ASSERT_GE(seq.size(), 4u) << to_string(t);
    // Initialised is re-entered on start only if the state differed; it starts there anyway.
    EXPECT_EQ(seq[0], ThreadState::Ready) << to_string(t);
    EXPECT_EQ(seq[1], ThreadState::Waiting) << to_string(t);
    EXPECT_NE(std::find(seq.begin(), seq.end(), ThreadState::Running), seq.end()) << to_string(t);
    EXPECT_EQ(seq.back(), ThreadState::Terminated) << to_string(t);
  }
  EXPECT_EQ(rig.left->opens.load(), 1);
  EXPECT_EQ(rig.left->closes.load(), 1);
  EXPECT_EQ(rig.right->closes.load(), 1);
  EXPECT_EQ(rig.force->closes.load(), 1);

  // Restart: Initialised -> Ready -> Waiting again, counters reset.
  s.start_capturing();
  EXPECT_TRUE(wait_until([&] { return all_waiting(s); }));
  EXPECT_EQ(s.counters().rounds, 0);
  s.stop_capturing();
  EXPECT_EQ(rig.left->opens.load(), 2);
  EXPECT_EQ(rig.left->closes.load(), 2);
}

TEST(CaptureSession, PairsEachRoundWithNearestForceSample) {
  Rig rig;
  // Left and right frames of three rounds; right lags left by 1 ms.
  for (int k = 0; k < 3; ++k) {
    rig.left->push({k, 0.100 + 0.030 * k});
    rig.right->push({k, 0.101 + 0.030 * k});
  }
  // 1 kHz force: read k returns the samples up to the round time.
  rig.force->push({force_batch(0, 110, 0.0)});      // 0 .. 0.109
  rig.force->push({force_batch(110, 30, 0.110)});   // .. 0.139
  rig.force->push({force_batch(140, 30, 0.140)});   // .. 0.169
  rig.force->push({force_batch(170, 30, 0.170)});   // .. 0.199
  CaptureSession s(rig.devices(), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return all_waiting(s); }));
  for (int k = 0; k < 4; ++k) round_at(rig, s, 0.110 + 0.030 * k);
  ASSERT_TRUE(wait_until([&] { return c.pair_count() >= 3; }));
  s.stop_capturing();
  ASSERT_GE(c.r->pairs.size(), 3u);  // the 4th round pairs the fakes' unscripted next frames
  for (int k = 0; k < 3; ++k) {
    const auto& p = c.r->pairs[static_cast<std::size_t>(k)];
    EXPECT_EQ(p.left.index, k);
    EXPECT_EQ(p.right.index, k);
    EXPECT_EQ(p.left.source, hal::SourceId::Left);
    EXPECT_EQ(p.right.source, hal::SourceId::Right);
    ASSERT_TRUE(p.force) << "pair " << k;
    // Pair time 0.1005 + 0.03 k: the samples at 0.100 + 0.03k and 0.101 + 0.03k are 0.5 ms
    // away either side; the earlier wins the tie (up to rounding), i.e. serial 100 + 30 k
    // or 101 + 30 k -- and never a sample more than 0.5 ms away.
    EXPECT_NEAR(p.force->time_s, p.time_s(), 0.0005 + 1e-9) << "pair " << k;
    EXPECT_NEAR(static_cast<double>(p.force->serial), 100.5 + 30 * k, 0.5 + 1e-9);
  }
  const auto counters = s.counters();
  EXPECT_EQ(counters.pairs, static_cast<std::int64_t>(c.r->pairs.size()));
  EXPECT_EQ(counters.dropped_left, 0);
  EXPECT_NEAR(counters.skew_last_s, 0.001, 1e-9);
}

TEST(CaptureSession, NoForceSampleLostAcrossRounds) {
  Rig rig;
  std::uint64_t serial = 0;
  for (int k = 0; k < 20; ++k) {
    const int n = 25 + (k % 3) * 5;  // uneven batches, like a real interrogator
    rig.force->push({force_batch(serial, n, serial / 1000.0)});
    serial += static_cast<std::uint64_t>(n);
  }
  CaptureSession s(rig.devices(), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return all_waiting(s); }));
  for (int k = 0; k < 20; ++k) round_at(rig, s, 0.03 * (k + 1));
  s.stop_capturing();
  ASSERT_EQ(c.r->force.size(), serial);
  for (std::size_t i = 0; i < c.r->force.size(); ++i) ASSERT_EQ(c.r->force[i].serial, i);
  EXPECT_EQ(s.counters().force_samples, static_cast<std::int64_t>(serial));
  EXPECT_EQ(s.counters().force_serial_gaps, 0);
}

TEST(CaptureSession, CountsForceSerialGapsAndDroppedFrames) {
  Rig rig;
  rig.force->push({force_batch(0, 10, 0.0)});
  rig.force->push({force_batch(15, 10, 0.015)});  // 10..14 never delivered
  for (std::int64_t i : {0, 1, 4, 5}) rig.left->push({i, i / 30.0});
  for (std::int64_t i : {0, 1, 2, 3}) rig.right->push({i, i / 30.0});
  CaptureSession s(rig.devices(), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return all_waiting(s); }));
  for (int k = 0; k < 4; ++k) round_at(rig, s, 0.2 + 0.03 * k);
  s.stop_capturing();
  const auto counters = s.counters();
  EXPECT_EQ(counters.force_serial_gaps, 5);
  EXPECT_EQ(counters.force_samples, 20);
  EXPECT_EQ(counters.dropped_left, 2);
  EXPECT_EQ(counters.dropped_right, 0);
  EXPECT_EQ(counters.rounds, 4);
  // Frames 4, 5 (left) and 2, 3 (right) are 33-67 ms apart: never paired, all counted.
  EXPECT_EQ(counters.pairs, 2);
  EXPECT_EQ(counters.unpaired_right, 2);
  EXPECT_EQ(counters.unpaired_left, 2);
}

TEST(CaptureSession, UnpluggedCameraTerminatesItsThreadWithAMessage) {
  Rig rig;
  rig.left->push({0, 0.0});
  rig.right->push({0, 0.0});
  rig.right->push({0, 0.0, "device unplugged (ENODEV)", true});
  CaptureSession s(rig.devices(false), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return all_waiting(s, false); }));
  round_at(rig, s, 0.03, false);
  EXPECT_EQ(c.pair_count(), 1u);
  rig.clock->set_s(0.06);
  s.trigger_round();
  ASSERT_TRUE(wait_until([&] { return s.state(CaptureThread::Right) == ThreadState::Terminated; }));
  const QString status = s.device_status(CaptureThread::Right);
  EXPECT_TRUE(status.contains("right camera fake:right")) << status.toStdString();
  EXPECT_TRUE(status.contains("unplugged")) << status.toStdString();
  EXPECT_FALSE(status.contains('\n'));
  EXPECT_TRUE(s.device_status(CaptureThread::Left).isEmpty());
  // The left grabber finished round 2 (else round 3 would find it busy and it would skip 2).
  ASSERT_TRUE(wait_until([&] {
    return rig.left->grabs_done.load() >= 2 && s.state(CaptureThread::Left) == ThreadState::Waiting;
  }));
  // Later rounds cannot pair: no stale right frame is reused.
  rig.clock->set_s(0.09);
  s.trigger_round();
  ASSERT_TRUE(wait_until([&] { return rig.left->grabs_done.load() >= 3; }));
  s.stop_capturing();
  EXPECT_EQ(c.pair_count(), 1u);
  EXPECT_EQ(rig.right->closes.load(), 0);  // it closed itself; close() after that is a no-op
  ASSERT_EQ(c.status_count(), 1u);
}

TEST(CaptureSession, TransientTimeoutBlocksThenRecovers) {
  Rig rig;
  rig.left->push({0, 0.00});
  rig.left->push({1, 0.03, "timeout after 0.2 s"});
  rig.left->push({2, 0.06});
  for (int k = 0; k < 3; ++k) rig.right->push({k, 0.03 * k});
  CaptureSession s(rig.devices(false), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return all_waiting(s, false); }));
  round_at(rig, s, 0.03, false);
  rig.clock->set_s(0.06);
  s.trigger_round();
  ASSERT_TRUE(wait_until([&] {
    return s.state(CaptureThread::Left) == ThreadState::Blocked && rig.right->grabs_done.load() >= 2 &&
           s.state(CaptureThread::Right) == ThreadState::Waiting;
  }));
  EXPECT_TRUE(s.device_status(CaptureThread::Left).contains("timeout"));
  round_at(rig, s, 0.09, false);  // recovers: waiting again, message cleared
  EXPECT_TRUE(s.device_status(CaptureThread::Left).isEmpty());
  s.stop_capturing();
  ASSERT_EQ(c.r->statuses.size(), 2u);
  EXPECT_TRUE(c.r->statuses[1].second.isEmpty());
  EXPECT_GE(c.r->pairs.size(), 2u);
  auto left_states = c.states_of(CaptureThread::Left);
  EXPECT_NE(std::find(left_states.begin(), left_states.end(), ThreadState::Blocked), left_states.end());
}

TEST(CaptureSession, OpenFailureAndExceptionsBecomeStatusNotCrashes) {
  Rig rig;
  rig.left->fail_open = true;
  rig.right->push({0, 0.0, "", false, /*throw_exception=*/true});
  CaptureSession s(rig.devices(false), rig.clock, manual_rounds());
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return s.state(CaptureThread::Left) == ThreadState::Terminated; }));
  EXPECT_TRUE(s.device_status(CaptureThread::Left).contains("cannot open: no such device"));
  ASSERT_TRUE(wait_until([&] { return s.state(CaptureThread::Right) == ThreadState::Waiting; }));
  s.trigger_round();
  ASSERT_TRUE(wait_until([&] { return s.state(CaptureThread::Right) == ThreadState::Terminated; }));
  EXPECT_TRUE(s.device_status(CaptureThread::Right).contains("internal error: fake driver exploded"));
  s.stop_capturing();
  EXPECT_EQ(c.pair_count(), 0u);
}

TEST(CaptureSession, TimerDrivesRoundsAndStopJoinsEvenWhileAGrabBlocks) {
  Rig rig;
  auto clock = std::make_shared<MonotonicClock>();
  rig.right->block_when_empty = true;  // the right camera never delivers: grabs block until timeout
  CaptureOptions o;
  o.round_period_s = 0.010;
  o.grab_timeout_s = 0.3;
  CaptureDevices d = rig.devices();
  CaptureSession s(std::move(d), clock, o);
  Collector c(s);
  s.start_capturing();
  ASSERT_TRUE(wait_until([&] { return s.counters().rounds >= 10; }, 5.0));
  const auto t0 = std::chrono::steady_clock::now();
  s.stop_capturing();
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(stop_s, o.grab_timeout_s + 1.0);  // at most one grab timeout, not a hang
  for (auto t : {CaptureThread::Left, CaptureThread::Right, CaptureThread::Force})
    EXPECT_EQ(s.state(t), ThreadState::Terminated);
  EXPECT_EQ(c.pair_count(), 0u);  // never a pair with a missing eye
  EXPECT_GT(s.counters().incomplete_rounds, 0);
  EXPECT_FALSE(std::isnan(s.counters().period_mean_s));
  // No further rounds after stop.
  const auto rounds = s.counters().rounds;
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(s.counters().rounds, rounds);
}

TEST(CaptureSession, DestroyingWhileCapturingJoinsThreads) {
  Rig rig;
  CaptureOptions o;
  o.round_period_s = 0.005;
  {
    CaptureSession s(rig.devices(), std::make_shared<MonotonicClock>(), o);
    Collector c(s);
    s.start_capturing();
    ASSERT_TRUE(wait_until([&] { return c.pair_count() >= 5; }));
  }  // destructor stops; ASan checks for leaks and use-after-free
  EXPECT_EQ(rig.left->closes.load(), 1);
  EXPECT_EQ(rig.right->closes.load(), 1);
  EXPECT_EQ(rig.force->closes.load(), 1);
}

}  // namespace
}  // namespace palpation::acquisition
