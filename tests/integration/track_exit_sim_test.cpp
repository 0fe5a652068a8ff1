// The tool-tip tracker on the simulated rig's tool exit (issue 10): the tool leaves the view
// through the nearest border, stays out 1.5 s, and comes back turned by 25 deg and 1.1x nearer.
// Whatever the tracker's reacquisition does, it must never report the tool while it is out of
// view, nor lock on the wrong place when it comes back. Some runs check the second
// (30 pairs); tests/bench/bench_reacquire measures the latency over many runs.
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

struct ExitRun {
  int hidden = 0, false_ok = 0, wrong = 0, good_after = 0, searched_with_probe = 0, probe_on_tracked = 0;
  std::int64_t reappear = -1, back = -1;
};

// One exit of 1.5 s at start_s, tail_s after it; every ok / reacquired frame more than 1 px
// from the truth is a failure of its own.
void run_exit(int seed, double start_s, double tail_s, ExitRun& run) {
  SimRigOptions o;
  o.seed = seed;
  o.image_noise_sigma = 2.0;
  o.tool_exit = true;
  o.tool_exit_start_s = start_s;
  o.tool_exit_duration_s = 1.5;
  o.seconds = o.tool_exit_start_s + o.tool_exit_duration_s + tail_s;
  auto rig_r = SimRig::create(o);
  ASSERT_TRUE(rig_r.ok()) << rig_r.error();
  const SimRig& rig = **rig_r;
  auto g = tracking::geometry_from_q(rig.model().Q());
  ASSERT_TRUE(g.ok()) << g.error();
  tracking::ToolTipTracker tracker;
  cv::Mat lb, rb, l, r;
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
    // while lost, at most the frame's hypotheses (the bank's and Fourier-Mellin's); empty on a
    // tracked frame.
    const auto& probe = tracker.last_reacquisition();
    if (k > 0 && s.status == TrackStatus::ok) run.probe_on_tracked += !probe.tried.empty();
    if (!probe.tried.empty()) {
      ++run.searched_with_probe;
      EXPECT_LE(static_cast<int>(probe.tried.size()),
                tracker.options().reacquire_hypotheses_per_frame + tracker.options().reacquire_log_polar_places);
      for (const auto& v : probe.verified) EXPECT_LT(v.first, probe.tried.size());
    }
    if (!tt.visible) {
      ++run.hidden;
      run.false_ok += good;
      continue;
    }
    if (run.hidden > 0 && run.reappear < 0) run.reappear = k;
    if (!good || run.reappear < 0) continue;
    if (run.back < 0) run.back = k;
    ++run.good_after;
    const double err = std::max(cv::norm(s.left_px - tt.left_px), cv::norm(s.right_px - tt.right_px));
    if (!(err <= 1.0)) {
      ++run.wrong;
      ADD_FAILURE() << "frame " << k << ": " << to_string(s.status) << " " << err << " px from the truth";
    }
  }
  std::printf("tool exit (seed %d at %.2f s): %d frames hidden, %d false ok; back after %s; %d ok/reacquired frames after, %d wrong\n",
              seed, start_s, run.hidden, run.false_ok, run.back < 0 ? "never" : (std::to_string(run.back - run.reappear) + " frames").c_str(),
              run.good_after, run.wrong);
}

TEST(TrackExitSim, NeverOkWhileOutOfViewAndNoWrongLockAfter) {
  ExitRun run;
  run_exit(1, 4.45, 3.0, run);
  EXPECT_GE(run.searched_with_probe, 30);  // the tracker searched while the tool was out (and said what it tried)
  EXPECT_EQ(run.probe_on_tracked, 0);
  EXPECT_GE(run.hidden, 45);  // the point was really out of view (1.5 s out plus parts of the exit and re-entry)
  EXPECT_GT(run.reappear, 0);
  EXPECT_EQ(run.false_ok, 0);
  EXPECT_EQ(run.wrong, 0);
  // Back within the second (30 pairs; 6 measured here, the confirmation included),
  // although the tool came back turned by 25 deg and 1.1x nearer.
  EXPECT_GE(run.back, 0);
  EXPECT_LE(run.back - run.reappear, 30);
}

// bench_reacquire's exit run 9 (seed 2 at 4.45 s): the tool comes back fast; before the
// jaw-end check it was reacquired a serration (4-10 px) along the jaw, or pulled there by the
// confirming frames, and tracked there for the rest of the run (145 frames): the true place
// and those along the jaw all align above 0.98. Found while still moving fast; before session
// 16 the confirming frames refused the lagging track until it slowed down (over a second).
// Now back after 12 pairs; 39 without Fourier-Mellin's estimates (reacquire_log_polar_places
// = 0, reacquire_log_polar_second_start = false), so the second pins them.
TEST(TrackExitSim, NotLockedASerrationAlongTheJawWhenBackFast) {
  ExitRun run;
  run_exit(2, 4.45, 6.0, run);
  EXPECT_GT(run.reappear, 0);
  EXPECT_EQ(run.false_ok, 0);
  EXPECT_EQ(run.wrong, 0);
  EXPECT_GE(run.back, 0);
  EXPECT_LE(run.back - run.reappear, 30);
  EXPECT_GE(run.good_after, 90);  // tracked for the rest of the run once back
}

// Issue 10, part 1 (a refusal only where no consistent match exists). In the rig's seed-2 run
// of bench_reacquire with the exit at 3.0 s, SGBM and the grey patches all put the click's
// coarse right match one serration (~8 px) off on the jaw; the gradient NCC's true peak then
// lies on the fine window's edge, and the intensity and aligned matches find the look-alike,
// whose right patch matches back 8 px from the click: initialize() refused the click. The
// coarse match moved back by that offset gives the true match.
TEST(TrackExitSim, StartsWhereEveryCoarseRightMatchIsASerrationOff) {
  SimRigOptions o;
  o.seed = 2;
  o.image_noise_sigma = 2.0;
  o.tool_exit = true;
  o.tool_exit_start_s = 3.0;
  o.tool_exit_duration_s = 1.5;
  o.seconds = 3.0 + 1.5 + 6.0;
  auto rig_r = SimRig::create(o);
  ASSERT_TRUE(rig_r.ok()) << rig_r.error();
  const SimRig& rig = **rig_r;
  auto g = tracking::geometry_from_q(rig.model().Q());
  ASSERT_TRUE(g.ok()) << g.error();
  cv::Mat lb, rb, l, r;
  rig.render(0, lb, rb);
  cv::cvtColor(lb, l, cv::COLOR_BGR2GRAY);
  cv::cvtColor(rb, r, cv::COLOR_BGR2GRAY);
  const hal::sim::ToolTruth tt = rig.tool_truth(0.0);

  tracking::ToolTipTrackerOptions without;
  without.initial_period_shift = false;
  tracking::ToolTipTracker refusing(without);
  const auto refused = refusing.initialize(l, r, tt.left_px, *g, lb);
  ASSERT_FALSE(refused.ok()) << "the case this test is about no longer arises";
  EXPECT_NE(refused.error().find("match back"), std::string::npos) << refused.error();

  tracking::ToolTipTracker tracker;
  const auto init = tracker.initialize(l, r, tt.left_px, *g, lb);
  ASSERT_TRUE(init.ok()) << init.error();
  EXPECT_NEAR(std::abs(tracker.initial_match().period_shift_px), 8.0, 2.0);
  EXPECT_LE(tracker.initial_match().left_right_error_px, tracker.options().max_left_right_error_px);
  EXPECT_LT(cv::norm(init->right_px - tt.right_px), 0.5) << init->right_px << " truth " << tt.right_px;
  EXPECT_LT(cv::norm(init->left_px - tt.left_px), 0.5);
}

}  // namespace
}  // namespace palpation
