// The live palpation loop on the simulated rig in real time, headless (the capture session's
// grabber and force threads + the live pipeline's tracking and analysis workers, as in
// `palpation live`): pairs skipped, per-pair worker time and frame age, press-to-point latency,
// tracking accuracy against the rig's truth, grouping against the rig's truth, RSS at the
// start and the end. The right-eye frame-to-screen latency and the GUI thread's stalls are
// printed by `palpation-workstation --print-stats` (docs/live.md). Not run by ctest.
//
//   bench_live [--seconds S=60] [--seed N=1] [--sim-seconds X=30] [--tumor oval] [--load-threads N=0]
//
// The simulated run loops every X s (the tool jumps back to its start): the bench clicks the
// tool again at each lap's start, as a user would, and scores each lap from its click.
// --load-threads N adds N threads spinning on the CPU (a busy machine) to report skips under load.
#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <pipeline/live_pipeline.h>
#include <pipeline/process_memory.h>
#include <tracking/calibration_io.h>

#include <QCoreApplication>

#include <algorithm>
#include <atomic>
#include <clocale>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <unistd.h>

using namespace palpation;

namespace {

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

const char* arg(int argc, char** argv, const char* name, const char* fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return argv[i + 1];
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = std::atof(arg(argc, argv, "--seconds", "60"));
  const int load_threads = std::atoi(arg(argc, argv, "--load-threads", "0"));
  acquisition::DeviceSelection sel;
  sel.sim.seed = static_cast<std::uint64_t>(std::atoll(arg(argc, argv, "--seed", "1")));
  sel.sim.seconds = std::atof(arg(argc, argv, "--sim-seconds", "30"));
  sel.sim.fps = 1.0 / 0.030;  // as the workstation's simulated cameras
  auto tumor = hal::sim::parse_tumor(arg(argc, argv, "--tumor", "oval"));
  if (!tumor) {
    std::fprintf(stderr, "bench_live: --tumor: %s\n", tumor.error().c_str());
    return 2;
  }
  sel.sim.tumor = *tumor;

  int qt_argc = 1;
  QCoreApplication app(qt_argc, argv);
  std::setlocale(LC_NUMERIC, "C");  // Qt adopted the user's locale
  auto calib = tracking::load_calibration(std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml");
  if (!calib) {
    std::fprintf(stderr, "bench_live: %s\n", calib.error().c_str());
    return 1;
  }
  auto clock = std::make_shared<MonotonicClock>();
  auto devices = acquisition::make_rig_devices(sel, clock);
  if (!devices) {
    std::fprintf(stderr, "bench_live: %s\n", devices.error().c_str());
    return 1;
  }
  const auto rig = devices->sim_rig;
  const double lap_s = rig->duration_s();

  std::atomic<bool> spin{true};
  std::vector<std::thread> load;
  for (int i = 0; i < load_threads; ++i)
    load.emplace_back([&spin] {
      volatile double x = 1.0;
      while (spin.load(std::memory_order_relaxed)) x = x * 1.0000001 + 1e-9;
    });

  pipeline::LivePipelineOptions po;
  po.palpation.analysis.contrast.homogeneous_cv = -1;
  pipeline::LivePipeline live(*calib, clock, po);
  acquisition::CaptureSession session(std::move(devices->devices), clock);

  // Accuracy per processed pair against the rig's truth at that pair's scene time.
  std::mutex acc_mutex;
  long ok = 0, scored = 0;
  double e2 = 0, ez = 0;
  QObject::connect(&live, &pipeline::LivePipeline::frameReady, &live,
                   [&](std::shared_ptr<const pipeline::LiveFrame> f) {
                     const double scene_t = std::fmod(f->time_s, lap_s);
                     if (scene_t < 0.5 || scene_t > lap_s - 0.5) return;  // around the lap's jump and click
                     const auto t = rig->tool_truth(scene_t);
                     if (!t.visible) return;
                     std::lock_guard<std::mutex> lock(acc_mutex);
                     ++scored;
                     if (f->tool.state != pipeline::ToolState::ok) return;
                     ++ok;
                     e2 += std::pow(f->tool.left_px.x - t.left_px.x, 2) + std::pow(f->tool.left_px.y - t.left_px.y, 2);
                     ez += std::pow(f->tool.position_mm.z - t.tip_mm.z, 2);
                   },
                   Qt::DirectConnection);
  // Release -> point latency per point, by how many points the map already had (the
  // regrouping and regions over all points grow with them).
  std::vector<double> latency_by_point_ms;
  QObject::connect(&live, &pipeline::LivePipeline::palpationChanged, &live,
                   [&](std::shared_ptr<const pipeline::PalpationSnapshot> snap) {
                     if (!snap->analysis) return;
                     const double now = clock->now_s();
                     const auto& pts = snap->analysis->points;
                     for (std::size_t i = latency_by_point_ms.size(); i < pts.size(); ++i)
                       latency_by_point_ms.push_back((now - pts[i].press.t_release_s) * 1000.0);
                   },
                   Qt::DirectConnection);
  pipeline::LivePipeline* p = &live;
  QObject::connect(&session, &acquisition::CaptureSession::pairReady, p,
                   [p](const hal::StereoPair& pair) { p->submit_pair(pair); }, Qt::DirectConnection);
  QObject::connect(&session, &acquisition::CaptureSession::forceSamples, p,
                   [p](const std::vector<hal::ForceSample>& s) { p->submit_force(s); }, Qt::DirectConnection);

  const auto t0 = rig->tool_truth(0.0);
  std::printf("bench_live: %.0f s on the simulated rig (phantom %s, seed %llu, %.0f s laps), load average %s, %d load threads\n",
              seconds, hal::sim::to_string(sel.sim.tumor), static_cast<unsigned long long>(sel.sim.seed), lap_s,
              loadavg().c_str(), load_threads);
  live.request_click({t0.left_px.x, t0.left_px.y}, 0.0);
  session.start_capturing();
  double rss_start = 0;
  int lap = 0;
  const double start = clock->now_s();
  while (clock->now_s() - start < seconds) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const double now = clock->now_s();
    if (rss_start == 0 && now - start > 5.0) rss_start = pipeline::resident_memory_mb();  // after the buffers have grown
    if (static_cast<int>(now / lap_s) > lap) {  // a new lap: click the tool where it starts again
      lap = static_cast<int>(now / lap_s);
      live.request_click({t0.left_px.x, t0.left_px.y}, lap * lap_s);
    }
  }
  session.stop_capturing();
  const double rss_before_finish = pipeline::resident_memory_mb();
  if (Status s = live.finish(); !s) std::fprintf(stderr, "bench_live: %s\n", s.error().c_str());
  spin = false;
  for (auto& t : load) t.join();

  const auto s = live.stats();
  const auto c = session.counters();
  std::printf("capture: rounds %lld, pairs %lld, dropped L/R %lld/%lld, late rounds %lld, force samples %lld\n",
              static_cast<long long>(c.rounds), static_cast<long long>(c.pairs), static_cast<long long>(c.dropped_left),
              static_cast<long long>(c.dropped_right), static_cast<long long>(c.late_rounds),
              static_cast<long long>(c.force_samples));
  std::printf("pipeline: pairs received %lld, processed %lld, skipped %lld; while tracking %lld: ok %lld, lost %lld, "
              "reacquired %lld\n",
              static_cast<long long>(s.pairs_received), static_cast<long long>(s.pairs_processed),
              static_cast<long long>(s.pairs_skipped), static_cast<long long>(s.pairs_while_tracking),
              static_cast<long long>(s.pairs_tracked_ok), static_cast<long long>(s.pairs_lost),
              static_cast<long long>(s.pairs_reacquired));
  std::printf("force: %lld samples received, %lld analysed (none dropped: %s)\n", static_cast<long long>(s.force_samples),
              static_cast<long long>(s.force_rows_analysed), s.force_samples == s.force_rows_analysed ? "yes" : "NO");
  auto lat = [](const char* name, const pipeline::LatencyStats& l) {
    std::printf("%-34s p50 %8.2f ms   p99 %8.2f ms   max %8.2f ms   (n=%lld)\n", name, l.p50_ms, l.p99_ms, l.max_ms,
                static_cast<long long>(l.count));
  };
  lat("pair received -> frame ready", s.process);
  lat("frame timestamp -> frame ready", s.frame_age);
  lat("press release -> point published", s.press_latency);
  lat("online analysis per new press", s.analysis);
  for (std::size_t b = 0; b < latency_by_point_ms.size(); b += 50) {
    std::vector<double> v(latency_by_point_ms.begin() + static_cast<long>(b),
                          latency_by_point_ms.begin() + static_cast<long>(std::min(b + 50, latency_by_point_ms.size())));
    std::sort(v.begin(), v.end());
    std::printf("  points %3zu-%3zu: release -> point median %.0f ms, max %.0f ms\n", b + 1, b + v.size(), v[v.size() / 2],
                v.back());
  }
  {
    std::lock_guard<std::mutex> lock(acc_mutex);
    std::printf("accuracy vs truth: %ld of %ld scored pairs ok (%.1f %%), RMS 2-D %.3f px, depth %.3f mm\n", ok, scored,
                100.0 * static_cast<double>(ok) / std::max<long>(scored, 1), std::sqrt(e2 / (2.0 * std::max<long>(ok, 1))),
                std::sqrt(ez / std::max<long>(ok, 1)));
  }
  // Grouping against the truth: each point's class against the stiffness of the nearest
  // scripted press (by image position at contact).
  const auto snap = live.snapshot();
  int right = 0, grouped = 0;
  if (snap->analysis) {
    const auto presses = rig->presses();
    for (const auto& pt : snap->analysis->points) {
      if (pt.cls == stiffness::StiffnessClass::None) continue;
      const hal::sim::PressTruth* best = nullptr;
      for (const auto& q : presses)
        if (!best || cv::norm(q.contact_left_px - pt.press.contact_px) < cv::norm(best->contact_left_px - pt.press.contact_px))
          best = &q;
      ++grouped;
      right += best && best->stiff == (pt.cls == stiffness::StiffnessClass::Stiff);
    }
    std::printf("grouping: %zu points, %d grouped, %d agree with the rig's truth; %s\n", snap->analysis->points.size(),
                grouped, right, snap->analysis->message.c_str());
  }
  std::printf("memory: RSS %.1f MB at 5 s, %.1f MB at the end (%.0f s); online analysis holds %zu force rows\n", rss_start,
              rss_before_finish, seconds, s.retained_force_rows);
  std::printf("load average at the end: %s\n", loadavg().c_str());
  return 0;
}
