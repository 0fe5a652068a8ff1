// The tool-tip tracker on the simulated rig's tool exit (issue 10): the tool leaves the view
// through the nearest border, stays out 1.5 s, and comes back turned by 25 deg and 1.1x nearer.
// Whatever the tracker's reacquisition does, it must never report the tool while it is out of
// view, nor lock on the wrong place when it comes back. The latency is printed, not checked
// (tests/bench/bench_reacquire measures it over many runs).
#include <hal/sim/sim_rig.h>
#include <tracking/tool_tip_tracker.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace palpation {
namespace {

using hal::sim::SimRig;
using hal::sim::SimRigOptions;
using tracking::TrackStatus;

TEST(TrackExitSim, NeverOkWhileOutOfViewAndNoWrongLockAfter) {
  SimRigOptions o;
  o.seed = 1;
  o.image_noise_sigma = 2.0;
  o.tool_exit = true;
  o.tool_exit_start_s = 4.45;
  o.tool_exit_duration_s = 1.5;
  o.seconds = o.tool_exit_start_s + o.tool_exit_duration_s + 3.0;
  auto rig_r = SimRig::create(o);
  ASSERT_TRUE(rig_r.ok()) << rig_r.error();
  const SimRig& rig = **rig_r;
  auto g = tracking::geometry_from_q(rig.model().Q());
  ASSERT_TRUE(g.ok()) << g.error();
  tracking::ToolTipTracker tracker;
  cv::Mat lb, rb, l, r;
  int hidden = 0, false_ok = 0, wrong = 0, good_after = 0, searched_with_probe = 0, probe_on_tracked = 0;
  std::int64_t reappear = -1, back = -1;
  for (std::int64_t k = 0; k < rig.frame_count(); ++k) {
    rig.render(k, lb, rb);
    cv::cvtColor(lb, l, cv::COLOR_BGR2GRAY);
    cv::cvtColor(rb, r, cv::COLOR_BGR2GRAY);
    const hal::sim::ToolTruth tt = rig.tool_truth(static_cast<double>(k) / o.fps);
    tracking::TrackSample s;
    if (k == 0) {
      auto init = tracker.initialize(l, r, tt.left_px, *g, lb);
      ASSERT_TRUE(init.ok()) << init.error();
      s = *init;
    } else {
      s = tracker.track(l, r, 1.0 / o.fps);
    }
    const bool good = s.status == TrackStatus::ok || s.status == TrackStatus::reacquired;
    // The diagnostics of the search (bench_reacquire --trace): filled on a frame searched
    // while lost, at most the frame's hypotheses; empty on a tracked frame.
    const auto& probe = tracker.last_reacquisition();
    if (k > 0 && s.status == TrackStatus::ok) probe_on_tracked += !probe.tried.empty();
    if (!probe.tried.empty()) {
      ++searched_with_probe;
      EXPECT_LE(static_cast<int>(probe.tried.size()), tracker.options().reacquire_hypotheses_per_frame);
      for (const auto& v : probe.verified) EXPECT_LT(v.first, probe.tried.size());
    }
    if (!tt.visible) {
      ++hidden;
      false_ok += good;
      continue;
    }
    if (hidden > 0 && reappear < 0) reappear = k;
    if (!good || reappear < 0) continue;
    if (back < 0) back = k;
    ++good_after;
    const double err = std::max(cv::norm(s.left_px - tt.left_px), cv::norm(s.right_px - tt.right_px));
    if (!(err <= 1.0)) {
      ++wrong;
      ADD_FAILURE() << "frame " << k << ": " << to_string(s.status) << " " << err << " px from the truth";
    }
  }
  std::printf("tool exit: %d frames hidden, %d false ok; back after %s; %d ok/reacquired frames after, %d wrong\n", hidden,
              false_ok, back < 0 ? "never" : (std::to_string(back - reappear) + " frames").c_str(), good_after, wrong);
  EXPECT_GE(searched_with_probe, 30);  // the tracker searched while the tool was out (and said what it tried)
  EXPECT_EQ(probe_on_tracked, 0);
  EXPECT_GE(hidden, 45);  // the point was really out of view (1.5 s out plus parts of the exit and re-entry)
  EXPECT_GT(reappear, 0);
  EXPECT_EQ(false_ok, 0);
  EXPECT_EQ(wrong, 0);
  // Back within the second (30 pairs; 12 measured here, the confirmation included),
  // although the tool came back turned by 25 deg and 1.1x nearer.
  EXPECT_GE(back, 0);
  EXPECT_LE(back - reappear, 30);
}

}  // namespace
}  // namespace palpation
