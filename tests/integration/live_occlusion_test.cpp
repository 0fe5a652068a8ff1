// The tracker's recovery after an occlusion behaves live as it does offline: the live
// pipeline, fed the simulated rig's occluded phantom pair by pair (in lockstep, so no pair is
// skipped), reports exactly the statuses the offline ToolTipTracker gives on the same frames,
// says lost while the tool is hidden (never ok), and resumes by itself after the tool comes
// back. How soon is the tracker's (8.3 s here, the same offline; issue 10 cuts it): printed.
#include <hal/sim/sim_rig.h>
#include <pipeline/live_pipeline.h>
#include <tracking/calibration_io.h>
#include <tracking/tool_tip_tracker.h>
#include <tracking/triangulation.h>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cstdio>
#include <mutex>
#include <thread>

namespace palpation {
namespace {

TEST(LiveOcclusion, LiveStatusesEqualTheOfflineTrackersAndTheTrackResumes) {
  hal::sim::SimRigOptions o;
  o.seconds = 20.0;  // the occlusion at 8-9.5 s, then 10 s to come back
  o.occlusion = true;  // covers the tracked point from 40 % of the run for 1.5 s
  auto rig_r = hal::sim::SimRig::create(o);
  ASSERT_TRUE(rig_r.ok()) << rig_r.error();
  const auto& rig = **rig_r;
  auto calib = tracking::load_calibration(std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml");
  ASSERT_TRUE(calib.ok()) << calib.error();
  const auto frames = rig.frame_count();
  const auto t0 = rig.tool_truth(0.0);

  // Offline: the tracker on the rectified frames (the repository's calibration of this rig is
  // the identity rectification, so the rendered frames are what the pipeline tracks).
  auto g = tracking::geometry_from_projections(calib->P1, calib->P2);
  ASSERT_TRUE(g.ok());
  std::vector<tracking::TrackStatus> offline;
  {
    tracking::ToolTipTracker tracker;
    cv::Mat lb, rb, l, r;
    for (std::int64_t k = 0; k < frames; ++k) {
      rig.render(k, lb, rb);
      cv::cvtColor(lb, l, cv::COLOR_BGR2GRAY);
      cv::cvtColor(rb, r, cv::COLOR_BGR2GRAY);
      if (k == 0) {
        auto init = tracker.initialize(l, r, t0.left_px, *g, lb);
        ASSERT_TRUE(init.ok()) << init.error();
        offline.push_back(init->status);
      } else {
        offline.push_back(tracker.track(l, r, 1.0 / o.fps).status);
      }
    }
  }

  // Live, pair by pair.
  std::mutex m;
  std::vector<std::shared_ptr<const pipeline::LiveFrame>> got;
  pipeline::LivePipeline live(*calib, std::make_shared<MonotonicClock>());
  QObject::connect(&live, &pipeline::LivePipeline::frameReady, &live,
                   [&](std::shared_ptr<const pipeline::LiveFrame> f) {
                     std::lock_guard<std::mutex> lock(m);
                     got.push_back(std::move(f));
                   },
                   Qt::DirectConnection);
  live.request_click(t0.left_px, 0.0);
  for (std::int64_t k = 0; k < frames; ++k) {
    hal::StereoPair p;
    p.index = k;
    rig.render(k, p.left.image, p.right.image);
    p.left.index = p.right.index = k;
    p.left.time_s = p.right.time_s = static_cast<double>(k) / o.fps;
    live.submit_force(rig.force_samples(p.left.time_s, p.left.time_s + 1.0 / o.fps));
    live.submit_pair(p);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    for (;;) {  // lockstep: the next pair only once this one is processed
      {
        std::lock_guard<std::mutex> lock(m);
        if (static_cast<std::int64_t>(got.size()) == k + 1) break;
      }
      ASSERT_LT(std::chrono::steady_clock::now(), until) << "pair " << k << " not processed";
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  ASSERT_TRUE(live.finish().ok());
  EXPECT_EQ(live.stats().pairs_skipped, 0);
  ASSERT_EQ(static_cast<std::int64_t>(got.size()), frames);

  int hidden = 0, lost_while_hidden = 0, false_ok = 0, mismatches = 0;
  double hidden_end_s = -1, resumed_s = -1;
  for (std::int64_t k = 0; k < frames; ++k) {
    const auto& f = *got[static_cast<std::size_t>(k)];
    const auto want = offline[static_cast<std::size_t>(k)];
    const auto state = f.tool.state;
    const bool same = (want == tracking::TrackStatus::ok && state == pipeline::ToolState::ok) ||
                      (want == tracking::TrackStatus::lost && state == pipeline::ToolState::lost) ||
                      (want == tracking::TrackStatus::reacquired && state == pipeline::ToolState::reacquired);
    mismatches += !same;
    const bool visible = rig.tool_truth(f.time_s).visible;
    if (!visible) {
      ++hidden;
      hidden_end_s = f.time_s;
      lost_while_hidden += state == pipeline::ToolState::lost;
      false_ok += state == pipeline::ToolState::ok;
      EXPECT_FALSE(std::isfinite(f.tool.left_px.x)) << "a lost track carries no position, t=" << f.time_s;
    } else if (hidden_end_s >= 0 && resumed_s < 0 && state != pipeline::ToolState::lost) {
      resumed_s = f.time_s;
    }
  }
  std::printf("live occlusion: %d pairs hidden, %d lost while hidden, resumed %.2f s after the tool reappeared, "
              "%d statuses differ from offline\n",
              hidden, lost_while_hidden, resumed_s - hidden_end_s, mismatches);
  ASSERT_GT(hidden, 10);
  EXPECT_EQ(false_ok, 0);
  EXPECT_EQ(lost_while_hidden, hidden);  // the view says lost the whole time the tool is hidden
  EXPECT_EQ(mismatches, 0);              // live behaves as offline
  EXPECT_GT(resumed_s, 0) << "the track never resumed by itself";
}

}  // namespace
}  // namespace palpation
