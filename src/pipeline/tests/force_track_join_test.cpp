// The incremental force/track join gives what the whole-stream join gives, however the
// samples and rows arrive, and never invents a position (before the first row, across a gap).
#include <pipeline/force_track_join.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace palpation::pipeline {
namespace {

std::vector<hal::ForceSample> force_at_1khz(double t0, double t1) {
  std::vector<hal::ForceSample> out;
  std::uint64_t serial = 0;
  for (double t = t0; t < t1; t += 0.001) {
    hal::ForceSample s;
    s.time_s = t;
    s.serial = serial++;
    s.f_n = 2.0 + std::sin(t);
    s.force_valid = serial % 97 != 0;  // a few invalid samples
    out.push_back(s);
  }
  return out;
}

std::vector<TrackPoint> track_at_30hz(double t0, double t1) {
  std::vector<TrackPoint> out;
  for (double t = t0; t < t1; t += 1.0 / 30.0) {
    const bool lost = t > 1.0 && t < 1.5;  // a lost stretch: NaN rows
    const double nan = std::nan("");
    out.push_back({t, lost ? cv::Point3d(nan, nan, nan) : cv::Point3d(t, 2 * t, 50 - t),
                   lost ? cv::Point2d(nan, nan) : cv::Point2d(100 + t, 200 - t)});
  }
  out.erase(out.begin() + 60, out.begin() + 70);  // skipped pairs: a 0.37 s gap (beyond max_gap_s)
  return out;
}

bool same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

// The join as palpation analyze --session did it before the joiner existed (an index walk over
// the whole track), kept here as the independent reference.
stiffness::PalpationLog reference_join(const std::vector<hal::ForceSample>& force, const std::vector<TrackPoint>& tr,
                                       double max_gap_s) {
  stiffness::PalpationLog log;
  std::size_t j = 0;
  const double nan = std::nan("");
  for (const auto& s : force) {
    while (j + 1 < tr.size() && tr[j + 1].time_s <= s.time_s) ++j;
    cv::Point3d p(nan, nan, nan);
    cv::Point2d q(nan, nan);
    if (j + 1 < tr.size() && tr[j].time_s <= s.time_s && tr[j + 1].time_s - tr[j].time_s <= max_gap_s) {
      const double a = (s.time_s - tr[j].time_s) / (tr[j + 1].time_s - tr[j].time_s);
      p = tr[j].mm + (tr[j + 1].mm - tr[j].mm) * a;
      q = tr[j].px + (tr[j + 1].px - tr[j].px) * a;
    }
    log.time_s.push_back(s.time_s);
    log.force_n.push_back(s.force_valid ? s.f_n : nan);
    log.tool_mm.push_back(p);
    log.image_px.push_back(q);
  }
  return log;
}

TEST(ForceTrackJoiner, IncrementalEqualsWholeStreamWhateverTheChunking) {
  const auto force = force_at_1khz(0.0, 3.0);
  const auto track = track_at_30hz(0.05, 2.9);
  const auto whole = reference_join(force, track, 0.2);
  ASSERT_EQ(whole.size(), force.size());
  const auto offline = join_force_and_track(force, track, 0.2);
  ASSERT_EQ(offline.size(), whole.size());
  for (std::size_t i = 0; i < whole.size(); ++i) {
    ASSERT_TRUE(same(offline.tool_mm[i].y, whole.tool_mm[i].y)) << i;
    ASSERT_TRUE(same(offline.image_px[i].x, whole.image_px[i].x)) << i;
  }
  std::mt19937 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    ForceTrackJoiner j(0.2);
    stiffness::PalpationLog out;
    std::size_t fi = 0, ti = 0;
    while (fi < force.size() || ti < track.size()) {
      // Force in batches of 1..80 samples, a track row now and then, in the order a capture
      // session delivers them (force leads the pairs by up to a round).
      const std::size_t nf = std::uniform_int_distribution<std::size_t>(1, 80)(rng);
      for (std::size_t k = 0; k < nf && fi < force.size(); ++k) j.add_force(force[fi++]);
      if (ti < track.size() && (fi >= force.size() || track[ti].time_s < force[fi - 1].time_s)) j.add_track(track[ti++]);
      j.take(out);
    }
    j.take(out, true);
    ASSERT_EQ(out.size(), whole.size());
    for (std::size_t i = 0; i < out.size(); ++i) {
      ASSERT_EQ(out.time_s[i], whole.time_s[i]);
      ASSERT_TRUE(same(out.force_n[i], whole.force_n[i])) << i;
      ASSERT_TRUE(same(out.tool_mm[i].x, whole.tool_mm[i].x)) << i;
      ASSERT_TRUE(same(out.image_px[i].y, whole.image_px[i].y)) << i;
    }
    EXPECT_EQ(j.pending_force(), 0u);
  }
}

TEST(ForceTrackJoiner, NeverInventsAPosition) {
  const auto force = force_at_1khz(0.0, 3.0);
  const auto track = track_at_30hz(0.05, 2.9);
  const auto log = join_force_and_track(force, track, 0.2);
  for (std::size_t i = 0; i < log.size(); ++i) {
    const double t = log.time_s[i];
    if (t < 0.05 || t > track.back().time_s) {
      EXPECT_TRUE(std::isnan(log.tool_mm[i].x)) << "t=" << t;
    }
    if (t > 1.04 && t < 1.46) {
      EXPECT_TRUE(std::isnan(log.tool_mm[i].x)) << "lost stretch, t=" << t;
    }
    if (t > track[59].time_s && t < track[60].time_s) {
      EXPECT_TRUE(std::isnan(log.tool_mm[i].x)) << "gap, t=" << t;
    }
    if (!force[i].force_valid) {
      EXPECT_TRUE(std::isnan(log.force_n[i]));
    }
  }
  // Between two close rows the position is the linear interpolation in time.
  const std::size_t i = 300;  // t = 0.3 s
  const double t = log.time_s[i];
  EXPECT_NEAR(log.tool_mm[i].x, t, 1e-12);
  EXPECT_NEAR(log.image_px[i].y, 200 - t, 1e-12);
}

TEST(ForceTrackJoiner, HoldsNothingWithoutBoundWhenOneStreamStops) {
  ForceTrackJoiner j(0.2);
  stiffness::PalpationLog out;
  // No force at all (--force none): track rows are not hoarded.
  for (int k = 0; k < 3000; ++k) j.add_track({k / 30.0, {1, 2, 3}, {4, 5}});
  EXPECT_LE(j.held_track_rows(), 2 + static_cast<std::size_t>(ForceTrackJoiner::kHorizonS * 30) + 1);
  // The cameras stall: force samples wait at most kHorizonS, then go out without a position.
  std::uint64_t serial = 0;
  for (int k = 0; k < 10000; ++k) {
    hal::ForceSample s;
    s.time_s = 100.0 + k * 0.001;
    s.serial = serial++;
    s.force_valid = true;
    j.add_force(s);
    j.take(out);
  }
  EXPECT_LE(j.pending_force(), static_cast<std::size_t>(ForceTrackJoiner::kHorizonS * 1000) + 2);
  ASSERT_GT(out.size(), 7000u);
  for (std::size_t i = 0; i < out.size(); ++i) ASSERT_TRUE(std::isnan(out.tool_mm[i].x));
}

TEST(ForceTrackJoiner, WaitsForARowAfterTheSample) {
  ForceTrackJoiner j(0.2);
  hal::ForceSample s;
  s.time_s = 1.0;
  s.f_n = 3.0;
  s.force_valid = true;
  j.add_track({0.98, {1, 2, 3}, {4, 5}});
  j.add_force(s);
  stiffness::PalpationLog out;
  EXPECT_EQ(j.take(out), 0u);  // a later row may still bracket it
  j.add_track({1.01, {2, 2, 3}, {5, 5}});
  EXPECT_EQ(j.take(out), 1u);
  EXPECT_NEAR(out.tool_mm[0].x, 1.0 + (1.0 - 0.98) / 0.03, 1e-9);
  EXPECT_EQ(out.force_n[0], 3.0);
}

}  // namespace
}  // namespace palpation::pipeline
