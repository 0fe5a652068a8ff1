// Live surface tracking on the simulated lung: the worker gives exactly what the surface
// library gives offline on the same frames (positions, eq. 3.18 strain), ranks the pairs and
// draws a map after its first analysis, finds the stereo disparity the rig's truth has, and
// refuses bad requests with a one-line reason.
#include <pipeline/live_surface.h>

#include <hal/sim/sim_rig.h>
#include <surface/strain.h>
#include <surface/surface_tracker.h>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

namespace palpation::pipeline {
namespace {

std::shared_ptr<const hal::sim::SimRig> lung_rig(double seconds) {
  hal::sim::SimRigOptions o;
  o.scenario = hal::sim::Scenario::Lung;
  o.seconds = seconds;
  o.seed = 1;
  auto r = hal::sim::SimRig::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return r.ok() ? *r : nullptr;
}

std::shared_ptr<const LiveFrame> lung_frame(const hal::sim::SimRig& rig, std::int64_t k) {
  auto f = std::make_shared<LiveFrame>();
  rig.render(k, f->left_bgr, f->right_bgr);  // the rig renders rectified pairs
  f->pair_index = f->left_frame = k;
  f->time_s = static_cast<double>(k) / rig.options().fps;
  f->rectified = true;
  return f;
}

// Waits until the worker published the snapshot of frame `frame` (or 10 s passed).
std::shared_ptr<const SurfaceSnapshot> wait_for_frame(const LiveSurface& s, std::int64_t frame) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  for (;;) {
    auto snap = s.latest();
    if ((snap->tracking && snap->frame >= frame) || std::chrono::steady_clock::now() > until) return snap;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

struct StartAnswer {
  std::mutex mutex;
  bool answered = false, started = false;
  QString message;
};

void listen(LiveSurface& s, StartAnswer& a) {
  QObject::connect(&s, &LiveSurface::startFinished, &s, [&a](bool ok, const QString& m) {
    std::lock_guard<std::mutex> lock(a.mutex);
    a.answered = true;
    a.started = ok;
    a.message = m;
  }, Qt::DirectConnection);
}

bool wait_answer(StartAnswer& a) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < until) {
    {
      std::lock_guard<std::mutex> lock(a.mutex);
      if (a.answered) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

TEST(LiveSurface, RefusesBadRequestsWithTheReason) {
  LiveSurface s;
  EXPECT_NE(s.start({}).error().find("no template"), std::string::npos);
  SurfaceRequest self;
  self.clicks = {{100, 100}, {200, 100}};
  self.pairs = {{1, 1}};
  EXPECT_NE(s.start(self).error().find("a template with itself"), std::string::npos);
  SurfaceRequest outside = self;
  outside.pairs = {{0, 2}};
  EXPECT_NE(s.start(outside).error().find("templates are 0..1"), std::string::npos);

  // A template reaching out of the image is refused on the frame, naming the click.
  auto rig = lung_rig(1.0);
  ASSERT_TRUE(rig);
  StartAnswer answer;
  listen(s, answer);
  SurfaceRequest border;
  border.clicks = {{3, 240}};
  ASSERT_TRUE(s.start(border));
  s.submit_frame(lung_frame(*rig, 0));
  ASSERT_TRUE(wait_answer(answer));
  EXPECT_FALSE(answer.started);
  EXPECT_TRUE(answer.message.startsWith("template 0 at (3.0, 240.0)")) << answer.message.toStdString();
  // After a refusal frames are not queued for a tracker that does not exist.
  s.submit_frame(lung_frame(*rig, 1));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(s.stats().frames_tracked, 0);
  EXPECT_FALSE(s.latest()->tracking);
}

// A restart that is refused ends the tracking that ran before it: the snapshot no longer says
// "tracking" with the old templates' numbers, it says why the new start failed.
TEST(LiveSurface, ARefusedRestartEndsTheOldTracking) {
  auto rig = lung_rig(1.0);
  ASSERT_TRUE(rig);
  LiveSurface s;
  StartAnswer first;
  listen(s, first);
  SurfaceRequest good;
  good.clicks = {{260, 220}, {340, 220}};
  ASSERT_TRUE(s.start(good));
  s.submit_frame(lung_frame(*rig, 0));
  ASSERT_TRUE(wait_answer(first));
  ASSERT_TRUE(first.started) << first.message.toStdString();
  s.submit_frame(lung_frame(*rig, 1));
  ASSERT_TRUE(wait_for_frame(s, 1)->tracking);

  {
    std::lock_guard<std::mutex> lock(first.mutex);
    first.answered = false;
  }
  SurfaceRequest border;
  border.clicks = {{3, 240}};
  ASSERT_TRUE(s.start(border));
  s.submit_frame(lung_frame(*rig, 2));
  ASSERT_TRUE(wait_answer(first));
  EXPECT_FALSE(first.started);
  const auto after = s.latest();
  EXPECT_FALSE(after->tracking);
  EXPECT_TRUE(after->status.startsWith("template 0 at (3.0, 240.0)")) << after->status.toStdString();
  const auto tracked = s.stats().frames_tracked;
  s.submit_frame(lung_frame(*rig, 3));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(s.stats().frames_tracked, tracked);  // the old tracker is gone
}

TEST(LiveSurface, GivesTheOfflineTrackersNumbersAndAMap) {
  const double seconds = 3.0;
  auto rig = lung_rig(seconds);
  ASSERT_TRUE(rig);
  const auto truth0 = rig->landmarks(0.0);
  ASSERT_EQ(truth0.size(), 16u);
  SurfaceRequest req;
  for (const auto& l : truth0) req.clicks.push_back(l.left_px);
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i + 1 < 4; ++i) req.pairs.push_back({4 * j + i, 4 * j + i + 1});  // along the rows

  LiveSurfaceOptions o;
  o.analysis_every_s = 1.0;
  LiveSurface live(o);
  StartAnswer answer;
  listen(live, answer);
  ASSERT_TRUE(live.start(req));

  auto offline = surface::SurfaceTracker::create(o.tracker);
  ASSERT_TRUE(offline.ok());
  std::vector<std::vector<surface::TemplateSample>> frames;
  cv::Mat grey;
  const std::int64_t n = rig->frame_count();
  std::shared_ptr<const SurfaceSnapshot> snap;
  for (std::int64_t k = 0; k < n; ++k) {
    auto f = lung_frame(*rig, k);
    live.submit_frame(f);
    cv::cvtColor(f->left_bgr, grey, cv::COLOR_BGR2GRAY);
    if (k == 0) {
      auto init = offline->initialize(grey, req.clicks);
      ASSERT_TRUE(init.ok());
      frames.push_back(*init);
      ASSERT_TRUE(wait_answer(answer));
      ASSERT_TRUE(answer.started) << answer.message.toStdString();
      EXPECT_TRUE(answer.message.contains("tracking 16 templates")) << answer.message.toStdString();
    } else {
      frames.push_back(offline->track(grey));
    }
    snap = wait_for_frame(live, k);
    ASSERT_EQ(snap->frame, k) << "the worker fell behind or skipped a frame";
    ASSERT_EQ(snap->samples.size(), frames.back().size());
    for (std::size_t i = 0; i < snap->samples.size(); ++i) {
      EXPECT_EQ(snap->samples[i].status, frames.back()[i].status);
      if (frames.back()[i].has_position()) {
        EXPECT_EQ(snap->samples[i].position_px.x, frames.back()[i].position_px.x) << "template " << i << " frame " << k;
        EXPECT_EQ(snap->samples[i].position_px.y, frames.back()[i].position_px.y);
      }
    }
  }
  EXPECT_EQ(live.stats().frames_skipped, 0);
  EXPECT_EQ(snap->ok + snap->reacquired, 16);

  // eq. 3.18 on the offline tracks, last frame, every pair.
  ASSERT_EQ(snap->strain_now.size(), req.pairs.size());
  for (std::size_t p = 0; p < req.pairs.size(); ++p) {
    std::vector<cv::Point2d> a, b;
    for (const auto& fr : frames) {
      a.push_back(fr[static_cast<std::size_t>(req.pairs[p].a)].position_px);
      b.push_back(fr[static_cast<std::size_t>(req.pairs[p].b)].position_px);
    }
    const double expected = surface::lateral_strain(a, b).back();
    EXPECT_NEAR(snap->strain_now[p], expected, 1e-12) << "pair " << p;
  }
  ASSERT_EQ(snap->strain_series.size(), std::min<std::size_t>(req.pairs.size(), o.plot_pairs));
  EXPECT_EQ(static_cast<std::int64_t>(snap->strain_series[0].size()), n);  // 3 s < the 10 s plot window

  // Ranked and mapped after the first analysis (every 1 s).
  ASSERT_EQ(snap->ranked.size(), req.pairs.size());
  int ranked = 0;
  for (const auto& r : snap->ranked) ranked += r.rank > 0;
  EXPECT_EQ(ranked, static_cast<int>(req.pairs.size()));
  ASSERT_TRUE(snap->map.has_value());
  EXPECT_FALSE(snap->map->damping.empty());

  // The disparity that moves the overlay onto the right eye: the truth's, within a pixel.
  std::vector<double> d;
  for (const auto& l : truth0) d.push_back(l.left_px.x - l.right_px.x);
  std::sort(d.begin(), d.end());
  EXPECT_NEAR(snap->disparity_px, 0.5 * (d[7] + d[8]), 1.0);

  // The overlay draws on the left view and, shifted, on the right one.
  cv::Mat left = lung_frame(*rig, n - 1)->left_bgr.clone(), before = left.clone();
  draw_surface_overlay(left, *snap, 0.0, true);
  EXPECT_GT(cv::norm(left, before, cv::NORM_L1), 0.0);
  const cv::Point2d p0 = snap->samples[0].position_px;
  EXPECT_NE(left.at<cv::Vec3b>(static_cast<int>(std::lround(p0.y)), static_cast<int>(std::lround(p0.x))),
            before.at<cv::Vec3b>(static_cast<int>(std::lround(p0.y)), static_cast<int>(std::lround(p0.x))));

  live.stop();
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (live.latest()->tracking && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_FALSE(live.latest()->tracking);
  EXPECT_EQ(live.latest()->status, QString("stopped"));
}


// The locks, under load from several threads (what the ThreadSanitizer run checks; cheap
// synthetic frames): frames submitted from one thread, start / stop / take_latest / stats from
// another, while the worker tracks.
TEST(LiveSurface, FramesFromOneThreadControlFromAnother) {
  cv::Mat texture(300, 400, CV_8UC3);
  cv::RNG rng(7);
  rng.fill(texture, cv::RNG::UNIFORM, 20, 235);
  cv::GaussianBlur(texture, texture, cv::Size(7, 7), 2.0);
  auto frame_at = [&](std::int64_t k) {
    auto f = std::make_shared<LiveFrame>();
    const int dx = static_cast<int>(k % 5);  // a small back-and-forth shift
    f->left_bgr = texture(cv::Rect(dx, 0, 320, 240)).clone();
    f->right_bgr = f->left_bgr.clone();
    f->time_s = static_cast<double>(k) / 30.0;
    f->pair_index = f->left_frame = k;
    return f;
  };
  LiveSurfaceOptions o;
  o.analysis_every_s = 0.2;
  o.tracker.threads = 2;
  LiveSurface live(o);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (std::int64_t k = 0; k < 120 && !done; ++k) {
      live.submit_frame(frame_at(k));
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    done = true;
  });
  SurfaceRequest req;
  req.clicks = {{100, 100}, {160, 100}, {220, 120}};
  int starts = 0, snapshots = 0;
  while (!done) {
    if (live.start(req)) ++starts;
    for (int i = 0; i < 5 && !done; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (auto s = live.take_latest()) snapshots += s->tracking;
      (void)live.stats();
    }
    live.stop();
  }
  producer.join();
  EXPECT_GT(starts, 0);
  EXPECT_GT(snapshots, 0);  // tracking happened between the starts and stops
  EXPECT_EQ(live.stats().frames_received, 120);
}

}  // namespace
}  // namespace palpation::pipeline
