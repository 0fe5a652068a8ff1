// Replay devices on a recorded session: order and timestamps, real time on a ManualClock,
// as fast as possible, pause/step/seek, end of session reported (not blocking).
#include "session_test_util.h"

#include <hal/replay.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

namespace fs = std::filesystem;
using namespace palpation;
using namespace palpation::hal;
using namespace palpation::hal::session;
using namespace palpation::hal::session::testing;

namespace {

constexpr int kFrames = 24;
constexpr double kFps = 30.0;

class ReplayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = scratch_dir("replay");
    auto w = SessionWriter::create(dir_, small_options(96, 64, 10));
    ASSERT_TRUE(w.ok()) << w.error();
    std::uint64_t serial = 0;
    for (int k = 0; k < kFrames; ++k) {
      std::vector<ForceSample> chunk;
      while (static_cast<double>(serial) / 1000.0 < (k + 1) / kFps) chunk.push_back(synthetic_force(serial++));
      StereoPair p = synthetic_pair(k, kFps);
      p.force = nearest_force_sample(chunk, p.time_s());
      ASSERT_TRUE((*w)->write_force(chunk).ok());
      ASSERT_TRUE((*w)->write_pair(p).ok());
    }
    total_force_ = serial;
    ASSERT_TRUE((*w)->close().ok());
    clock_ = std::make_shared<ManualClock>(100.0);  // origin unrelated to the session's
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::shared_ptr<ReplayTimeline> timeline(ReplayOptions o) {
    auto t = open_replay(dir_, o, clock_);
    EXPECT_TRUE(t.ok()) << t.error();
    return t.ok() ? *t : nullptr;
  }

  static void expect_frame(const Result<Frame>& f, int k, SourceId eye) {
    ASSERT_TRUE(f.ok()) << "expected frame " << k << ": " << f.error();
    EXPECT_EQ(f->index, k);
    EXPECT_EQ(f->source, eye);
    EXPECT_DOUBLE_EQ(f->time_s, k / kFps + (eye == SourceId::Right ? 0.0004 : 0.0));
    EXPECT_EQ(cv::norm(f->image, synthetic_image(k, eye), cv::NORM_INF), 0.0) << "pixels of frame " << k;
  }

  std::string dir_;
  std::uint64_t total_force_ = 0;
  std::shared_ptr<ManualClock> clock_;
};

}  // namespace

TEST_F(ReplayTest, AsFastAsPossibleDeliversEverythingInOrderThenEnds) {
  auto tl = timeline({ReplayMode::AsFastAsPossible, 1.0, false});
  ReplayCamera left(tl, SourceId::Left), right(tl, SourceId::Right);
  ReplayForceSensor force(tl);
  ASSERT_TRUE(left.open().ok() && right.open().ok() && force.open().ok());
  EXPECT_EQ(left.info().width, 96);
  EXPECT_DOUBLE_EQ(left.info().fps, 30.0);
  std::uint64_t next_serial = 0;
  for (int k = 0; k < kFrames; ++k) {
    expect_frame(left.grab(1.0), k, SourceId::Left);
    expect_frame(right.grab(1.0), k, SourceId::Right);
    auto samples = force.read(1.0);
    ASSERT_TRUE(samples.ok()) << samples.error();
    for (const auto& s : *samples) {
      EXPECT_EQ(s.serial, next_serial++);
      if (k < kFrames - 1) {
        EXPECT_LE(s.time_s, k / kFps + 0.0004);  // nothing from the future
      }
    }
  }
  EXPECT_EQ(next_serial, total_force_);  // the tail after the last frame came with it
  EXPECT_TRUE(left.at_end());
  const auto t0 = std::chrono::steady_clock::now();
  auto end = left.grab(5.0);
  auto fend = force.read(5.0);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);  // no block
  ASSERT_FALSE(end.ok());
  EXPECT_TRUE(is_end_of_session(end.error())) << end.error();
  ASSERT_FALSE(fend.ok());
  EXPECT_TRUE(is_end_of_session(fend.error())) << fend.error();
}

TEST_F(ReplayTest, RealTimeFollowsTheClockAndSkipsLateFrames) {
  auto tl = timeline({ReplayMode::RealTime, 1.0, false});
  ReplayCamera left(tl, SourceId::Left);
  ReplayForceSensor force(tl);
  ASSERT_TRUE(left.open().ok() && force.open().ok());
  expect_frame(left.grab(0.1), 0, SourceId::Left);  // the clock starts at the first grab
  auto none = left.grab(0.02);                      // clock has not moved: no new frame
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().find("timeout"), std::string::npos) << none.error();
  clock_->advance_s(1.0 / kFps + 0.001);
  expect_frame(left.grab(0.1), 1, SourceId::Left);
  clock_->advance_s(3.0 / kFps);  // consumer was too slow: frames 2, 3 skipped
  expect_frame(left.grab(0.1), 4, SourceId::Left);
  auto samples = force.read(0.1);
  ASSERT_TRUE(samples.ok()) << samples.error();
  EXPECT_EQ(samples->front().serial, 0u);
  EXPECT_NEAR(samples->back().time_s, 4.0 / kFps + 0.001, 0.0011);  // up to the session time now
  clock_->advance_s(0.1);  // session time 0.2343 s
  ASSERT_TRUE(tl->set_speed(2.0).ok());
  clock_->advance_s(0.1);  // at 2x: session time 0.4343 s, newest frame 13 (13/30 + 0.0004 s)
  expect_frame(left.grab(0.1), 13, SourceId::Left);
  EXPECT_FALSE(tl->set_speed(0.0).ok());
}

TEST_F(ReplayTest, RealTimeEndOfSessionIsReported) {
  auto tl = timeline({ReplayMode::RealTime, 1.0, false});
  ReplayCamera left(tl, SourceId::Left);
  ASSERT_TRUE(left.open().ok());
  expect_frame(left.grab(0.1), 0, SourceId::Left);
  clock_->advance_s(10.0);
  expect_frame(left.grab(0.1), kFrames - 1, SourceId::Left);
  auto end = left.grab(2.0);
  ASSERT_FALSE(end.ok());
  EXPECT_TRUE(is_end_of_session(end.error())) << end.error();
}

TEST_F(ReplayTest, PauseStepSeek) {
  auto tl = timeline({ReplayMode::RealTime, 1.0, true});
  ReplayCamera left(tl, SourceId::Left), right(tl, SourceId::Right);
  ReplayForceSensor force(tl);
  ASSERT_TRUE(left.open().ok() && right.open().ok() && force.open().ok());
  EXPECT_TRUE(tl->paused());
  expect_frame(left.grab(0.1), 0, SourceId::Left);  // paused at frame 0: it is shown once
  clock_->advance_s(1.0);
  auto paused = left.grab(0.02);
  ASSERT_FALSE(paused.ok());
  EXPECT_NE(paused.error().find("paused"), std::string::npos) << paused.error();

  tl->step();
  expect_frame(left.grab(0.1), 1, SourceId::Left);
  expect_frame(right.grab(0.1), 1, SourceId::Right);  // right eye: 0 was never grabbed, 1 is due

  ASSERT_TRUE(tl->seek(15).ok());
  expect_frame(left.grab(0.1), 15, SourceId::Left);  // across a segment boundary
  expect_frame(right.grab(0.1), 15, SourceId::Right);
  auto samples = force.read(0.1);
  ASSERT_TRUE(samples.ok()) << samples.error();
  EXPECT_GT(samples->front().time_s, 14 / kFps);  // continues after the frame before the target
  EXPECT_LE(samples->back().time_s, 15 / kFps + 0.0004);

  tl->step(-3);
  expect_frame(left.grab(0.1), 12, SourceId::Left);
  EXPECT_FALSE(tl->seek(kFrames).ok());
  EXPECT_FALSE(tl->seek(-1).ok());

  // Resume playing from the held frame in real time.
  tl->play();
  EXPECT_FALSE(tl->paused());
  clock_->advance_s(2.0 / kFps + 0.001);
  expect_frame(left.grab(0.1), 14, SourceId::Left);
}
