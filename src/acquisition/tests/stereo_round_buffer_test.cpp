#include <acquisition/force_history.h>
#include <acquisition/stereo_round_buffer.h>

#include <gtest/gtest.h>

#include <cmath>

#include "fake_devices.h"

namespace palpation::acquisition {
namespace {

using hal::SourceId;
using testing::force_batch;
using testing::force_sample;

hal::Frame frame(std::int64_t index, double time_s) {
  hal::Frame f;
  f.image = cv::Mat(2, 2, CV_8UC3, cv::Scalar::all(1));
  f.index = index;
  f.time_s = time_s;
  return f;
}

TEST(FrameIndexGaps, CountsSkippedIndices) {
  FrameIndexGaps gaps;
  EXPECT_EQ(gaps.observe(10), 0);  // first frame: nothing known before it
  EXPECT_EQ(gaps.observe(11), 0);
  EXPECT_EQ(gaps.observe(14), 2);  // 12 and 13 lost
  EXPECT_EQ(gaps.observe(15), 0);
  EXPECT_EQ(gaps.observe(3), 0);   // device restarted its counter: not a negative drop
  EXPECT_EQ(gaps.observe(5), 1);
}

TEST(ForceHistory, NearestPicksClosestSampleEitherSide) {
  ForceHistory h(5.0);
  h.append({force_sample(0, 0.0995, 1.0), force_sample(1, 0.1008, 2.0), force_sample(2, 0.1013, 3.0)});
  // 0.1010: 0.2 ms after serial 1, 0.3 ms before serial 2.
  auto s = h.nearest(0.1010, 0.05);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->serial, 1u);
  // 0.1000: 0.5 ms after serial 0, 0.8 ms before serial 1.
  EXPECT_EQ(h.nearest(0.1000, 0.05)->serial, 0u);
}

TEST(ForceHistory, NearestBeforeAfterAndTies) {
  ForceHistory h(5.0);  // dyadic times so the tie is exact
  h.append({force_sample(0, 1.0, 1.0), force_sample(1, 1.25, 2.0), force_sample(2, 1.5, 3.0)});
  EXPECT_EQ(h.nearest(1.1, 1.0)->serial, 0u);
  EXPECT_EQ(h.nearest(1.2, 1.0)->serial, 1u);
  EXPECT_EQ(h.nearest(1.375, 1.0)->serial, 1u);  // tie: the earlier sample
  EXPECT_EQ(h.nearest(0.5, 1.0)->serial, 0u);    // before all
  EXPECT_EQ(h.nearest(1.9, 1.0)->serial, 2u);    // after all
  EXPECT_FALSE(h.nearest(1.9, 0.05));            // too far: no force rather than a wrong one
  EXPECT_FALSE(h.nearest(std::nan(""), 1.0));
  EXPECT_TRUE(h.covers(1.5));
  EXPECT_FALSE(h.covers(1.5001));
}

TEST(ForceHistory, ForgetsOnlyOlderThanKeepWindow) {
  ForceHistory h(0.1);
  h.append(force_batch(0, 300, 0.0));  // 0 .. 0.299 s
  EXPECT_EQ(h.size(), 101u);           // 0.199 .. 0.299
  EXPECT_EQ(h.nearest(0.0, 1.0)->serial, 199u);
}

TEST(StereoRoundBuffer, PairsBothEyesOfARoundWithNearestForce) {
  CaptureOptions opt;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  force.append({force_sample(7, 0.0990, 1.0), force_sample(8, 0.1003, 2.0), force_sample(9, 0.1020, 3.0)});
  buf.open_round(1, 0.095);
  buf.put(SourceId::Left, 1, frame(3, 0.100), 0.101);
  EXPECT_TRUE(buf.take_ready(force, true, 0.101).empty());  // right eye missing
  buf.put(SourceId::Right, 1, frame(3, 0.102), 0.103);
  auto pairs = buf.take_ready(force, true, 0.103);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].index, 1);
  EXPECT_EQ(pairs[0].left.index, 3);
  EXPECT_EQ(pairs[0].right.index, 3);
  ASSERT_TRUE(pairs[0].force);
  EXPECT_EQ(pairs[0].force->serial, 8u);  // pair time 0.101: 0.1003 is nearest
  EXPECT_NEAR(buf.counters().skew_last_s, 0.002, 1e-12);
  EXPECT_NEAR(buf.counters().skew_max_abs_s, 0.002, 1e-12);
  EXPECT_EQ(buf.counters().pairs, 1);
  EXPECT_EQ(buf.counters().late_rounds, 0);
}

TEST(StereoRoundBuffer, PairWaitsUntilForceStreamPassesItsTime) {
  CaptureOptions opt;
  opt.force_pairing_wait_s = 0.1;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  force.append({force_sample(0, 0.090, 1.0)});  // only a sample before the pair so far
  buf.open_round(1, 0.095);
  buf.put(SourceId::Left, 1, frame(0, 0.100), 0.100);
  buf.put(SourceId::Right, 1, frame(0, 0.100), 0.100);
  EXPECT_TRUE(buf.take_ready(force, true, 0.101).empty());  // a nearer sample may still come
  force.append({force_sample(1, 0.1004, 2.0)});
  auto pairs = buf.take_ready(force, true, 0.102);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].force->serial, 1u);
}

TEST(StereoRoundBuffer, PairGivesUpWaitingForForceAfterTheWait) {
  CaptureOptions opt;
  opt.force_pairing_wait_s = 0.1;
  opt.max_force_distance_s = 0.05;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  force.append({force_sample(0, 0.020, 1.0)});  // 80 ms before the pair: too far to pair
  buf.open_round(1, 0.095);
  buf.put(SourceId::Left, 1, frame(0, 0.100), 0.100);
  buf.put(SourceId::Right, 1, frame(0, 0.100), 0.100);
  EXPECT_TRUE(buf.take_ready(force, true, 0.15).empty());
  auto pairs = buf.take_ready(force, true, 0.2001);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_FALSE(pairs[0].force);
  EXPECT_EQ(buf.counters().pairs_without_force, 1);
}

TEST(StereoRoundBuffer, NoLiveForceDeliversAtOnce) {
  StereoRoundBuffer buf(CaptureOptions{});
  ForceHistory force;
  buf.open_round(1, 0.0);
  buf.put(SourceId::Left, 1, frame(0, 0.0), 0.0);
  buf.put(SourceId::Right, 1, frame(0, 0.0), 0.0);
  EXPECT_EQ(buf.take_ready(force, false, 0.0).size(), 1u);
}

TEST(StereoRoundBuffer, CountsDropsLateAndIncompleteRounds) {
  CaptureOptions opt;
  opt.round_period_s = 0.030;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  // Round 1 on time, round 2: left only (right eye was busy), round 3 late (40 ms), right
  // jumps from index 0 to 3 (two frames dropped).
  buf.open_round(1, 0.00);
  buf.put(SourceId::Left, 1, frame(0, 0.00), 0.01);
  buf.put(SourceId::Right, 1, frame(0, 0.00), 0.01);
  buf.open_round(2, 0.03);
  buf.put(SourceId::Left, 2, frame(1, 0.03), 0.04);
  buf.open_round(3, 0.06);
  buf.put(SourceId::Left, 3, frame(2, 0.06), 0.07);
  buf.put(SourceId::Right, 3, frame(3, 0.065), 0.10);
  auto pairs = buf.take_ready(force, false, 0.10);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].index, 1);
  EXPECT_EQ(pairs[1].index, 3);
  const auto& c = buf.counters();
  EXPECT_EQ(c.pairs, 2);
  EXPECT_EQ(c.incomplete_rounds, 1);  // round 2
  EXPECT_EQ(c.late_rounds, 1);        // round 3 completed 40 ms after its trigger
  EXPECT_EQ(c.dropped_left, 0);
  EXPECT_EQ(c.dropped_right, 2);
  EXPECT_NEAR(c.skew_last_s, 0.005, 1e-12);
  EXPECT_EQ(c.unpaired_left, 1);  // round 2's left frame never had a partner
  EXPECT_EQ(buf.open_rounds(), 0u);
  EXPECT_EQ(buf.waiting_frames(), 0u);
}

TEST(StereoRoundBuffer, GrabbersStraddlingAFrameBoundaryArePairedByTime) {
  // Each round the right grabber gets the frame after the left one (it ran a few ms later,
  // across a frame boundary). Pairing by round would give a 30 ms skew for ever; pairing by
  // time discards one left frame and then pairs equal frames, one round later.
  CaptureOptions opt;
  opt.round_period_s = 0.030;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  for (int r = 1; r <= 4; ++r) {
    const double t = 0.03 * (r - 1);
    buf.open_round(r, t);
    buf.put(SourceId::Left, r, frame(r - 1, t), t + 0.005);
    buf.put(SourceId::Right, r, frame(r, t + 0.03), t + 0.006);
  }
  auto pairs = buf.take_ready(force, false, 0.2);
  ASSERT_EQ(pairs.size(), 3u);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_EQ(pairs[i].left.index, pairs[i].right.index);
    EXPECT_EQ(pairs[i].skew_s(), 0.0);
    EXPECT_EQ(pairs[i].index, static_cast<std::int64_t>(i) + 2);  // completed in the next round
  }
  EXPECT_EQ(buf.counters().unpaired_left, 1);  // frame 0 had no right partner
  EXPECT_EQ(buf.counters().skew_max_abs_s, 0.0);
  buf.close_open_rounds();
  EXPECT_EQ(buf.counters().unpaired_right, 1);  // frame 4 was still waiting at stop
  EXPECT_EQ(buf.waiting_frames(), 0u);
}

TEST(StereoRoundBuffer, FramesTooFarApartAreNeverPaired) {
  CaptureOptions opt;
  opt.max_pair_skew_s = 0.015;
  StereoRoundBuffer buf(opt);
  ForceHistory force;
  buf.open_round(1, 0.0);
  buf.put(SourceId::Left, 1, frame(0, 0.000), 0.0);
  buf.put(SourceId::Right, 1, frame(0, 0.016), 0.0);
  EXPECT_TRUE(buf.take_ready(force, false, 0.1).empty());
  EXPECT_EQ(buf.counters().unpaired_left, 1);
}

TEST(StereoRoundBuffer, AStuckEyeDoesNotGrowTheBuffer) {
  StereoRoundBuffer buf(CaptureOptions{});
  for (int r = 1; r <= 100; ++r) {
    buf.open_round(r, r * 0.03);
    buf.put(SourceId::Left, r, frame(r, r * 0.03), r * 0.03);
  }
  EXPECT_LE(buf.open_rounds(), 16u);
  EXPECT_LE(buf.waiting_frames(), 16u);  // the left frames waiting for a partner are given up too
  EXPECT_EQ(buf.counters().incomplete_rounds, 100 - static_cast<std::int64_t>(buf.open_rounds()));
}

}  // namespace
}  // namespace palpation::acquisition
