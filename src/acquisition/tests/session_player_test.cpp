// SessionPlayer: every pair in order, pixel-exact, with its force samples before it; the
// recorded timing on the given clock; pause / step / seek / range.
#include <acquisition/session_player.h>

#include "../../hal/tests/session_test_util.h"

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace palpation::acquisition {
namespace {

namespace ht = hal::session::testing;

constexpr int kPairs = 40;

// 40 pairs at 30 Hz (segments of 10), force at 1 kHz over the same span.
std::string make_session(const std::string& name) {
  const std::string dir = ht::scratch_dir(name);
  auto w = hal::session::SessionWriter::create(dir, ht::small_options());
  EXPECT_TRUE(w) << w.error();
  std::uint64_t serial = 0;
  for (int i = 0; i < kPairs; ++i) {
    auto pair = ht::synthetic_pair(i);
    std::vector<hal::ForceSample> force;
    while (static_cast<double>(serial) / 1000.0 <= pair.right.time_s) force.push_back(ht::synthetic_force(serial++));
    pair.force = force.back();
    EXPECT_TRUE((*w)->write_force(force));
    EXPECT_TRUE((*w)->write_pair(pair));
  }
  EXPECT_TRUE((*w)->write_force({ht::synthetic_force(serial), ht::synthetic_force(serial + 1)}));  // a tail
  EXPECT_TRUE((*w)->close());
  return dir;
}

// What a consumer saw, in order.
struct Seen {
  std::mutex mutex;
  std::vector<hal::StereoPair> pairs;
  std::vector<hal::ForceSample> force;
  std::vector<std::int64_t> seeks;
  std::vector<double> force_time_at_pair;  // newest force time when each pair arrived
  void attach(SessionPlayer& p) {
    QObject::connect(&p, &SessionPlayer::pairReady, &p, [this](const hal::StereoPair& pair) {
      std::lock_guard<std::mutex> l(mutex);
      pairs.push_back(pair);
      force_time_at_pair.push_back(force.empty() ? -1.0 : force.back().time_s);
    }, Qt::DirectConnection);
    QObject::connect(&p, &SessionPlayer::forceSamples, &p, [this](const std::vector<hal::ForceSample>& s) {
      std::lock_guard<std::mutex> l(mutex);
      force.insert(force.end(), s.begin(), s.end());
    }, Qt::DirectConnection);
    QObject::connect(&p, &SessionPlayer::seeked, &p, [this](qint64 pos) {
      std::lock_guard<std::mutex> l(mutex);
      seeks.push_back(pos);
    }, Qt::DirectConnection);
  }
  std::size_t count() {
    std::lock_guard<std::mutex> l(mutex);
    return pairs.size();
  }
};

bool wait_for(const std::function<bool()>& done, double seconds = 10.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return done();
}

TEST(SessionPlayer, AsFastDeliversEveryPairInOrderPixelExactWithItsForceFirst) {
  const std::string dir = make_session("s");
  SessionPlayerOptions o;
  o.as_fast = true;
  o.start_paused = true;
  auto p = SessionPlayer::open(dir, o, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(p) << p.error();
  Seen seen;
  seen.attach(**p);
  (*p)->play();
  ASSERT_TRUE((*p)->wait_until_finished(20.0));
  ASSERT_EQ(seen.pairs.size(), static_cast<std::size_t>(kPairs));
  auto session = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(session);
  for (int i = 0; i < kPairs; ++i) {
    const auto& pair = seen.pairs[static_cast<std::size_t>(i)];
    EXPECT_EQ(pair.index, i);
    EXPECT_TRUE(ht::same_pixels(pair.left.image, ht::synthetic_image(i, hal::SourceId::Left))) << i;
    EXPECT_TRUE(ht::same_pixels(pair.right.image, ht::synthetic_image(i, hal::SourceId::Right))) << i;
    EXPECT_DOUBLE_EQ(pair.left.time_s, i / 30.0);
    ASSERT_TRUE(pair.force.has_value());
    EXPECT_EQ(pair.force->serial, *(*session)->frames()[static_cast<std::size_t>(i)].force_serial);
    // The samples up to the pair's time went out before it.
    EXPECT_GE(seen.force_time_at_pair[static_cast<std::size_t>(i)], pair.force->time_s - 1e-12);
  }
  // Every sample once, in serial order, the tail after the last pair included.
  const auto force = (*session)->load_force();
  ASSERT_TRUE(force.ok()) << force.error();
  ASSERT_EQ(seen.force.size(), force->size());
  for (std::size_t i = 0; i < seen.force.size(); ++i) EXPECT_EQ(seen.force[i].serial, (*force)[i].serial);
  EXPECT_TRUE(seen.seeks.empty());
  EXPECT_EQ((*p)->stats().pairs_emitted, kPairs);
}

TEST(SessionPlayer, PacesPairsAtTheirRecordedTimesOnTheClockTimesTheSpeed) {
  const std::string dir = make_session("s");
  auto clock = std::make_shared<ManualClock>(100.0);
  SessionPlayerOptions o;
  o.speed = 2.0;
  // Paused until the consumer is attached: connecting while the player already emits is
  // allowed by Qt, but its connection lock is invisible to ThreadSanitizer.
  o.start_paused = true;
  auto p = SessionPlayer::open(dir, o, clock);
  ASSERT_TRUE(p) << p.error();
  Seen seen;
  seen.attach(**p);
  (*p)->play();
  ASSERT_TRUE(wait_for([&] { return seen.count() >= 1; }));  // the first pair at once
  // Pair 1 is recorded 1/30 s later: due 1/60 s of clock time later at 2x.
  clock->advance_s(0.012);
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_EQ(seen.count(), 1u) << "a pair came before its time";
  clock->advance_s(0.0047);  // 16.70 ms >= 16.67 ms
  EXPECT_TRUE(wait_for([&] { return seen.count() >= 2; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  EXPECT_EQ(seen.count(), 2u);
  // Speed 1 from here: pair 2 (1/30 s after pair 1) is due 33.3 ms of clock time later.
  ASSERT_TRUE((*p)->set_speed(1.0));
  clock->advance_s(0.020);  // would be due at 2x
  std::this_thread::sleep_for(std::chrono::milliseconds(40));
  EXPECT_EQ(seen.count(), 2u) << "the new speed did not hold";
  clock->advance_s(0.0134);
  EXPECT_TRUE(wait_for([&] { return seen.count() == 3; }));
  (*p)->stop();
  const auto s = (*p)->stats();
  EXPECT_EQ(s.late_pairs, 0) << "the clock only moves when told to: nothing is late";
}

TEST(SessionPlayer, PauseStepAndSeekDeliverTheFramesAskedFor) {
  const std::string dir = make_session("s");
  SessionPlayerOptions o;
  o.start_paused = true;
  auto p = SessionPlayer::open(dir, o, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(p) << p.error();
  Seen seen;
  seen.attach(**p);
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  EXPECT_EQ(seen.count(), 0u) << "paused: nothing plays";
  (*p)->step(1);
  ASSERT_TRUE(wait_for([&] { return seen.count() == 1; }));
  (*p)->step(1);
  ASSERT_TRUE(wait_for([&] { return seen.count() == 2; }));
  (*p)->step(-1);  // back to 0: a seek
  ASSERT_TRUE(wait_for([&] { return seen.count() == 3; }));
  {
    std::lock_guard<std::mutex> l(seen.mutex);
    EXPECT_EQ(seen.pairs[0].index, 0);
    EXPECT_EQ(seen.pairs[1].index, 1);
    EXPECT_EQ(seen.pairs[2].index, 0);
    ASSERT_EQ(seen.seeks.size(), 1u);
    EXPECT_EQ(seen.seeks[0], 0);
  }
  EXPECT_EQ((*p)->position(), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(seen.count(), 3u) << "a step pauses";
  // Seek to 30 and play as fast as possible to the end: pairs 30..39, force after frame 29.
  EXPECT_FALSE((*p)->seek(kPairs));
  ASSERT_TRUE((*p)->seek(30));
  (*p)->set_as_fast(true);
  const std::size_t force_before = [&] {
    std::lock_guard<std::mutex> l(seen.mutex);
    return seen.force.size();
  }();
  (*p)->play();
  ASSERT_TRUE((*p)->wait_until_finished(20.0));
  std::lock_guard<std::mutex> l(seen.mutex);
  ASSERT_EQ(seen.pairs.size(), 13u);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(seen.pairs[static_cast<std::size_t>(3 + i)].index, 30 + i);
  ASSERT_GT(seen.force.size(), force_before);
  EXPECT_GT(seen.force[force_before].time_s, std::max(29 / 30.0, 29 / 30.0 + 0.0004));
  EXPECT_LE(seen.force[force_before].time_s, 29 / 30.0 + 0.0004 + 0.0011);
}

TEST(SessionPlayer, PlaysOnlyTheRangeAndRefusesABadOne) {
  const std::string dir = make_session("s");
  SessionPlayerOptions o;
  o.as_fast = true;
  o.first_position = 5;
  o.last_position = 9;
  o.start_paused = true;
  auto p = SessionPlayer::open(dir, o, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(p) << p.error();
  Seen seen;
  seen.attach(**p);
  (*p)->play();
  ASSERT_TRUE((*p)->wait_until_finished(20.0));
  EXPECT_EQ((*p)->position(), 9);
  ASSERT_EQ(seen.count(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(seen.pairs[static_cast<std::size_t>(i)].index, 5 + i);
  o.first_position = kPairs;
  auto bad = SessionPlayer::open(dir, o, nullptr);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("outside"), std::string::npos) << bad.error();
  auto missing = SessionPlayer::open(dir + "_missing", {}, nullptr);
  EXPECT_FALSE(missing);
}

}  // namespace
}  // namespace palpation::acquisition
