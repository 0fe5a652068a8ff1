// capture_timing: runs a CaptureSession on the simulated rig headless (no GUI) and prints
// what the capture machinery achieved: round period and jitter, pairs, drops, late and
// incomplete rounds, left-right skew, force samples and the pairing offset.
//   capture_timing [SECONDS=30] [FPS=33.333]
#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>

#include <QCoreApplication>
#include <QTimer>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  QCoreApplication app(argc, argv);
  const double seconds = argc > 1 ? std::atof(argv[1]) : 30.0;
  const double fps = argc > 2 ? std::atof(argv[2]) : 1.0 / 0.030;
  if (!(seconds > 0) || !(fps > 0)) {
    std::fprintf(stderr, "capture_timing: usage: capture_timing [SECONDS>0] [FPS>0]\n");
    return 2;
  }
  auto clock = std::make_shared<palpation::MonotonicClock>();
  palpation::acquisition::DeviceSelection sel;
  sel.sim.fps = fps;
  auto devices = palpation::acquisition::make_rig_devices(sel, clock);
  if (!devices) {
    std::fprintf(stderr, "capture_timing: %s\n", devices.error().c_str());
    return 1;
  }
  palpation::acquisition::CaptureSession session(std::move(devices->devices), clock);
  std::vector<double> offsets_ms;
  std::vector<double> skews_ms;
  std::vector<double> gaps_ms;  // time between consecutive pair deliveries (GUI-side cadence)
  double last_delivery_s = std::nan("");
  QObject::connect(&session, &palpation::acquisition::CaptureSession::pairReady, &app,
                   [&](const palpation::hal::StereoPair& p) {
                     const double now = clock->now_s();
                     if (std::isfinite(last_delivery_s)) gaps_ms.push_back((now - last_delivery_s) * 1e3);
                     last_delivery_s = now;
                     skews_ms.push_back(std::abs(p.skew_s()) * 1e3);
                     if (p.force) offsets_ms.push_back(std::abs(p.force->time_s - p.time_s()) * 1e3);
                   });
  session.start_capturing();
  QTimer::singleShot(static_cast<int>(seconds * 1000), &app, &QCoreApplication::quit);
  app.exec();
  session.stop_capturing();
  const auto c = session.counters();
  auto pct = [](std::vector<double> v, double q) {
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * (v.size() - 1))];
  };
  std::printf("seconds=%.1f sim_fps=%.3f\n", seconds, fps);
  std::printf("rounds=%lld pairs=%lld (%.1f%% of rounds) late=%lld incomplete=%lld dropped_left=%lld dropped_right=%lld\n",
              static_cast<long long>(c.rounds), static_cast<long long>(c.pairs),
              c.rounds ? 100.0 * c.pairs / c.rounds : 0.0, static_cast<long long>(c.late_rounds),
              static_cast<long long>(c.incomplete_rounds), static_cast<long long>(c.dropped_left),
              static_cast<long long>(c.dropped_right));
  std::printf("unpaired_left=%lld unpaired_right=%lld\n", static_cast<long long>(c.unpaired_left),
              static_cast<long long>(c.unpaired_right));
  std::printf("round period mean=%.3f ms jitter rms=%.3f ms max=%.3f ms\n", c.period_mean_s * 1e3,
              c.period_jitter_rms_s * 1e3, c.period_jitter_max_s * 1e3);
  std::printf("skew |right-left| median=%.1f ms p95=%.1f ms max=%.1f ms\n", pct(skews_ms, 0.5), pct(skews_ms, 0.95),
              c.skew_max_abs_s * 1e3);
  std::printf("pair delivery interval median=%.1f ms p95=%.1f ms\n", pct(gaps_ms, 0.5), pct(gaps_ms, 0.95));
  std::printf("force samples=%lld (%.1f Hz) serial_gaps=%lld pairs_without_force=%lld pairing offset median=%.3f ms max=%.3f ms\n",
              static_cast<long long>(c.force_samples), c.force_samples / seconds,
              static_cast<long long>(c.force_serial_gaps), static_cast<long long>(c.pairs_without_force),
              pct(offsets_ms, 0.5), pct(offsets_ms, 1.0));
  return 0;
}
