// The live pipeline on synthetic pairs: clicks that cannot start a track say why, a slow
// consumer of its frames skips pairs (counted) but never blocks the producer nor loses a
// force sample, a stale force is never shown, and its files are written.
#include <pipeline/live_pipeline.h>

#include <tracking/calibration_io.h>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

namespace palpation::pipeline {
namespace {

namespace fs = std::filesystem;

tracking::StereoCalibration sim_calibration() {
  auto c = tracking::load_calibration(std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml");
  EXPECT_TRUE(c.ok()) << c.error();
  return c.ok() ? *c : tracking::StereoCalibration{};
}

cv::Mat textured(int seed) {
  cv::Mat m(480, 640, CV_8UC3);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(m, cv::RNG::UNIFORM, 30, 220);
  cv::GaussianBlur(m, m, cv::Size(5, 5), 1.5);
  return m;
}

hal::StereoPair make_pair(std::int64_t k, const cv::Mat& left, const cv::Mat& right) {
  hal::StereoPair p;
  p.index = k;
  p.left.image = left;
  p.right.image = right;
  p.left.index = p.right.index = k;
  p.left.time_s = p.right.time_s = static_cast<double>(k) / 30.0;
  p.left.source = hal::SourceId::Left;
  p.right.source = hal::SourceId::Right;
  return p;
}

std::vector<hal::ForceSample> force_between(double t0, double t1, std::uint64_t& serial) {
  std::vector<hal::ForceSample> v;
  for (double t = t0; t < t1 - 1e-9; t += 0.001) {
    hal::ForceSample s;
    s.time_s = t;
    s.serial = serial++;
    s.f_n = 0.1;
    s.force_valid = true;
    v.push_back(s);
  }
  return v;
}

// Collects what the workers emit (direct connections: called on the worker threads).
struct Received {
  std::mutex mutex;
  std::vector<std::pair<bool, std::string>> clicks;
  std::vector<std::shared_ptr<const LiveFrame>> frames;
  void connect(LivePipeline& p) {
    QObject::connect(&p, &LivePipeline::clickFinished, &p, [this](bool ok, const QString& m) {
      std::lock_guard<std::mutex> lock(mutex);
      clicks.emplace_back(ok, m.toStdString());
    }, Qt::DirectConnection);
    QObject::connect(&p, &LivePipeline::frameReady, &p, [this](std::shared_ptr<const LiveFrame> f) {
      std::lock_guard<std::mutex> lock(mutex);
      frames.push_back(std::move(f));
    }, Qt::DirectConnection);
  }
  std::size_t click_count() {
    std::lock_guard<std::mutex> lock(mutex);
    return clicks.size();
  }
};

bool wait_until(const std::function<bool()>& done, double seconds = 10.0) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

TEST(LivePipeline, WithoutCalibrationAClickIsRefusedWithTheReasonAndFramesStillFlow) {
  Received r;  // before the pipeline: it outlives the workers that call into it
  LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>());
  r.connect(p);
  p.request_click({320, 240});
  const cv::Mat img = textured(1);
  p.submit_pair(make_pair(0, img, img));
  ASSERT_TRUE(wait_until([&] { return r.click_count() == 1; }));
  ASSERT_TRUE(p.finish().ok());
  EXPECT_FALSE(r.clicks[0].first);
  EXPECT_NE(r.clicks[0].second.find("no stereo calibration"), std::string::npos) << r.clicks[0].second;
  ASSERT_EQ(r.frames.size(), 1u);
  EXPECT_FALSE(r.frames[0]->rectified);
  EXPECT_EQ(r.frames[0]->tool.state, ToolState::idle);
  EXPECT_FALSE(r.frames[0]->right_eye_bgr.empty());  // the surgeon still sees the frame and the cue
}

TEST(LivePipeline, ClicksOutsideTheImageOrOnFlatTissueDoNotStartATrack) {
  Received r;
  LivePipeline p(sim_calibration(), std::make_shared<MonotonicClock>());
  r.connect(p);
  const cv::Mat flat(480, 640, CV_8UC3, cv::Scalar(120, 110, 160));
  p.request_click({700, 100});
  p.submit_pair(make_pair(0, flat, flat));
  ASSERT_TRUE(wait_until([&] { return r.click_count() == 1; }));
  p.request_click({320, 240});
  p.submit_pair(make_pair(1, flat, flat));
  ASSERT_TRUE(wait_until([&] { return r.click_count() == 2; }));
  p.request_click({3, 240});
  const cv::Mat tex = textured(2);
  p.submit_pair(make_pair(2, tex, tex));
  ASSERT_TRUE(wait_until([&] { return r.click_count() == 3; }));
  ASSERT_TRUE(p.finish().ok());
  EXPECT_FALSE(r.clicks[0].first);
  EXPECT_NE(r.clicks[0].second.find("outside the 640x480 image"), std::string::npos) << r.clicks[0].second;
  EXPECT_FALSE(r.clicks[1].first);
  EXPECT_NE(r.clicks[1].second.find("no texture"), std::string::npos) << r.clicks[1].second;
  EXPECT_FALSE(r.clicks[2].first);
  EXPECT_NE(r.clicks[2].second.find("border"), std::string::npos) << r.clicks[2].second;
  for (const auto& m : r.clicks) EXPECT_EQ(m.second.find('\n'), std::string::npos);  // one line each
  for (const auto& f : r.frames) EXPECT_EQ(f->tool.state, ToolState::idle);
  EXPECT_EQ(p.stats().pairs_while_tracking, 0);
}

TEST(LivePipeline, AClickWaitsForThePairAtItsTime) {
  Received r;
  LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>());
  r.connect(p);
  p.request_click({10, 10}, 0.5);  // the pair at 0.5 s or later
  const cv::Mat img = textured(3);
  for (int k = 0; k < 14; ++k) p.submit_pair(make_pair(k, img, img));  // up to 0.433 s
  ASSERT_TRUE(wait_until([&] { return p.stats().pairs_processed + p.stats().pairs_skipped == 14; }));
  EXPECT_EQ(r.click_count(), 0u);
  p.submit_pair(make_pair(15, img, img));  // 0.5 s
  ASSERT_TRUE(wait_until([&] { return r.click_count() == 1; }));
  ASSERT_TRUE(p.finish().ok());
}

TEST(LivePipeline, ASlowConsumerSkipsPairsButNeverBlocksTheProducerNorLosesForce) {
  LivePipelineOptions o;
  o.max_pending_pairs = 2;
  const auto clock = std::make_shared<MonotonicClock>();
  LivePipeline p(std::nullopt, clock, o);
  // A consumer that takes 150 ms per frame, on the worker (as a blocked GUI would if it were
  // called directly): the worker falls far behind. Were the producer blocked by it, a submit
  // would take ~150 ms; queueing takes microseconds (100 ms leaves room for a loaded machine).
  QObject::connect(&p, &LivePipeline::frameReady, &p,
                   [](std::shared_ptr<const LiveFrame>) { std::this_thread::sleep_for(std::chrono::milliseconds(150)); },
                   Qt::DirectConnection);
  const cv::Mat img = textured(4);
  std::uint64_t serial = 0;
  double worst_submit_ms = 0;
  std::int64_t force_sent = 0;
  for (int k = 0; k < 30; ++k) {
    auto force = force_between(k / 30.0, (k + 1) / 30.0, serial);
    force_sent += static_cast<std::int64_t>(force.size());
    const auto t0 = std::chrono::steady_clock::now();
    p.submit_force(force);
    p.submit_pair(make_pair(k, img, img));
    worst_submit_ms = std::max(worst_submit_ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // 3x faster than real time
  }
  ASSERT_TRUE(p.finish().ok());
  const auto s = p.stats();
  EXPECT_LT(worst_submit_ms, 100.0) << "submitting must only queue";
  EXPECT_EQ(s.pairs_received, 30);
  EXPECT_GT(s.pairs_skipped, 0);
  EXPECT_EQ(s.pairs_processed + s.pairs_skipped, 30);  // nothing left queued, nothing lost uncounted
  EXPECT_EQ(s.force_samples, force_sent);
  EXPECT_EQ(s.force_rows_analysed, force_sent);  // every force sample reached the analysis
}

TEST(LivePipeline, AStaleForceIsNeverShown) {
  Received r;
  LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>());
  r.connect(p);
  const cv::Mat img = textured(5);
  std::uint64_t serial = 0;
  p.submit_force(force_between(0.0, 0.1, serial));  // the last sample at 0.099 s
  p.submit_pair(make_pair(3, img, img));            // 0.1 s: fresh
  p.submit_pair(make_pair(30, img, img));           // 1.0 s: 0.9 s after the newest sample
  ASSERT_TRUE(wait_until([&] {
    std::lock_guard<std::mutex> lock(r.mutex);
    return r.frames.size() == 2;
  }));
  ASSERT_TRUE(p.finish().ok());
  ASSERT_TRUE(r.frames[0]->force.has_value());
  EXPECT_NEAR(r.frames[0]->force->f_n, 0.1, 1e-12);
  EXPECT_FALSE(r.frames[1]->force.has_value());
}

TEST(LivePipeline, WritesItsFilesAndSaysWhenItCannot) {
  const fs::path dir = fs::temp_directory_path() / ("palpation_live_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  {
    LivePipelineOptions o;
    o.output_dir = dir.string();
    LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>(), o);
    const cv::Mat img = textured(6);
    std::uint64_t serial = 0;
    for (int k = 0; k < 5; ++k) {
      p.submit_force(force_between(k / 30.0, (k + 1) / 30.0, serial));
      p.submit_pair(make_pair(k, img, img));
      std::this_thread::sleep_for(std::chrono::milliseconds(40));
    }
    ASSERT_TRUE(p.finish().ok());
    ASSERT_TRUE(p.finish().ok());  // idempotent
    const auto s = p.stats();
    std::ifstream track(dir / "track.csv");
    std::string line;
    std::getline(track, line);
    EXPECT_EQ(line, "frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status");
    int rows = 0;
    while (std::getline(track, line)) {
      ++rows;
      EXPECT_EQ(line.substr(line.rfind(',') + 1), "lost");  // no track: no numbers
    }
    EXPECT_EQ(rows, s.pairs_processed);
    for (const char* f : {"points.csv", "summary.json", "palpation_log.csv", "map.png"}) EXPECT_TRUE(fs::exists(dir / f)) << f;
    std::ifstream log(dir / "palpation_log.csv");
    std::getline(log, line);
    EXPECT_EQ(line, "time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px");
  }
  fs::remove_all(dir);
  {
    LivePipelineOptions o;
    o.output_dir = "/proc/no/such/folder";
    LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>(), o);
    const Status s = p.finish();
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.error().find("cannot create the folder"), std::string::npos) << s.error();
  }
}

TEST(LivePipeline, MalformedPairsAreCountedNotProcessedAndNothingCrashes) {
  LivePipelineOptions o;
  o.max_pending_pairs = 8;  // none skipped: each pair is judged
  LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>(), o);
  const cv::Mat ok = textured(7);
  cv::Mat two(480, 640, CV_8UC2, cv::Scalar(1, 2)), wide(480, 641, CV_8UC3, cv::Scalar(0, 0, 0)), deep;
  ok.convertTo(deep, CV_16UC3);
  p.submit_pair(make_pair(0, two, two));
  p.submit_pair(make_pair(1, ok, wide));
  p.submit_pair(make_pair(2, deep, deep));
  p.submit_pair(make_pair(3, cv::Mat(), ok));
  p.submit_pair(make_pair(4, ok, ok));
  ASSERT_TRUE(p.finish().ok());
  const auto s = p.stats();
  EXPECT_EQ(s.pairs_received, 5);
  EXPECT_EQ(s.pairs_skipped, 0);
  EXPECT_EQ(s.pairs_invalid, 4);
  EXPECT_EQ(s.pairs_processed, 1);
  EXPECT_EQ(s.worker_errors, 0);
}

TEST(LivePipeline, AnOutputFolderThatCannotBeCreatedIsKnownBeforeTheRun) {
  LivePipelineOptions o;
  o.output_dir = "/proc/no/such/folder";
  o.output_option = "--live-out";
  LivePipeline p(std::nullopt, std::make_shared<MonotonicClock>(), o);
  const Status s = p.output_status();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error(), "--live-out /proc/no/such/folder: cannot create the folder");
  EXPECT_FALSE(p.finish().ok());
}

TEST(ClickSpec, ParsesXYAndTimeWithoutTheLocale) {
  auto a = parse_click_spec("321.5,221.25@2.5");
  ASSERT_TRUE(a.ok()) << a.error();
  EXPECT_EQ(a->px.x, 321.5);
  EXPECT_EQ(a->px.y, 221.25);
  EXPECT_EQ(a->at_time_s, 2.5);
  auto b = parse_click_spec("10,20");
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(std::isinf(b->at_time_s) && b->at_time_s < 0);
  for (const char* bad : {"", "10", "10,", ",20", "a,b", "10,20@", "10,20@x", "10;20", "1,5,20", "10,20@1,5", "nan,3"})
    EXPECT_FALSE(parse_click_spec(bad).ok()) << bad;
  auto neg = parse_click_spec("10,20@-1");
  ASSERT_FALSE(neg.ok());
  EXPECT_NE(neg.error().find(">= 0"), std::string::npos);
}

TEST(LatencyWindow, PercentilesOverABoundedWindow) {
  LatencyWindow w(100);
  for (int i = 1; i <= 100; ++i) w.add_ms(i);
  auto s = w.stats();
  EXPECT_EQ(s.count, 100);
  EXPECT_EQ(s.p50_ms, 51);
  EXPECT_EQ(s.p99_ms, 100);
  EXPECT_EQ(s.max_ms, 100);
  for (int i = 0; i < 100; ++i) w.add_ms(1.0);  // the window forgets the old values, not the max
  s = w.stats();
  EXPECT_EQ(s.count, 200);
  EXPECT_EQ(s.p99_ms, 1.0);
  EXPECT_EQ(s.max_ms, 100);
  w.add_ms(std::nan(""));
  EXPECT_EQ(w.stats().count, 200);
}

}  // namespace
}  // namespace palpation::pipeline
