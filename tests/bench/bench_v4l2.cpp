// V4L2 backend figures through the emulator (docs/acquisition.md "V4L2"): two emulated DVI2USB
// grabbers (YUYV 640x480, each on its own USB bus) at 30 Hz and at 60 Hz, the real V4l2Camera
// over the emulated kernel in real time (CLOCK_MONOTONIC, the emulator sleeping until each frame).
//  A. the capture session (30 ms rounds, both eyes, no force) for --seconds: pairs delivered per
//     round, frames the driver dropped (sequence gaps: no buffer queued; target 0), frames the
//     rounds left unread (superseded by a newer one: at 60 Hz every other frame), left-right skew
//     p99, CPU time of the grabber threads per frame (CLOCK_THREAD_CPUTIME_ID inside grab(),
//     YUYV -> BGR included, the emulator's own rendering subtracted), and the time from a
//     buffer's timestamp to the pair's delivery (pairReady) p50 / p99.
//  B. a consumer blocking in grab() on each eye for --seconds: buffer timestamp -> grab()
//     returns, p50 / p99 (target p99 < 5 ms), CPU per frame.
// Run: bench_v4l2 [--seconds S]   (default 60 per rate and part)
#include <acquisition/capture_session.h>
#include <hal/v4l2_camera.h>
#include <hal/v4l2_emulator.h>

#include <QCoreApplication>

#include <linux/videodev2.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

using namespace palpation;
using namespace palpation::hal;

namespace {

double pct(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(p / 100.0 * (v.size() - 1) + 0.5)));
  return v[i];
}

struct Rig {
  std::shared_ptr<V4l2Emulator> emu = std::make_shared<V4l2Emulator>();
  std::shared_ptr<MonotonicClock> clock = std::make_shared<MonotonicClock>();
  std::unique_ptr<V4l2Camera> left, right;
  explicit Rig(int fps) {
    for (int i = 0; i < 2; ++i) {
      EmulatedGrabber g;
      g.serial = i == 0 ? "BENCHL" : "BENCHR";
      g.bus_info = "usb-0000:00:14.0-" + std::to_string(i + 1);
      g.usb_bus = i + 1;
      g.formats = {V4L2_PIX_FMT_YUYV};
      g.sizes = {{640, 480}};
      g.rates = {fps};
      emu->add(g);
      V4l2Options o;
      o.match_serial = g.serial;
      o.fps = fps;
      o.name = std::string("emulated ") + (i == 0 ? "left" : "right");
      (i == 0 ? left : right) = std::make_unique<V4l2Camera>(o, emu, clock);
    }
  }
};

void session_run(int fps, double seconds) {
  Rig rig(fps);
  V4l2Camera* cams[2] = {rig.left.get(), rig.right.get()};
  acquisition::CaptureDevices devices;
  devices.left = std::move(rig.left);
  devices.right = std::move(rig.right);
  auto clock = rig.clock;
  struct Seen {
    std::mutex m;
    std::vector<double> skew_ms, delivery_ms;
  } seen;
  acquisition::CaptureSession session(std::move(devices), clock);
  QObject::connect(&session, &acquisition::CaptureSession::pairReady, &session, [&](const StereoPair& p) {
    const double now = clock->now_s();
    std::lock_guard<std::mutex> l(seen.m);
    seen.skew_ms.push_back(std::abs(p.skew_s()) * 1e3);
    seen.delivery_ms.push_back((now - p.left.time_s) * 1e3);
    seen.delivery_ms.push_back((now - p.right.time_s) * 1e3);
  }, Qt::DirectConnection);
  session.start_capturing();
  const double t_end = clock->now_s() + seconds;
  while (clock->now_s() < t_end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  session.stop_capturing();
  const auto c = session.counters();
  const V4l2Stats a = cams[0]->stats(), b = cams[1]->stats();
  const EmulatorStats e = rig.emu->total_stats();
  const double frames = static_cast<double>(a.frames + b.frames);
  std::printf("A. capture session, %d Hz, %.0f s: %s\n", fps, seconds, a.format.c_str());
  std::printf("   rounds %lld, pairs %lld (%.3f per round), incomplete rounds %lld, unpaired L/R %lld/%lld\n",
              static_cast<long long>(c.rounds), static_cast<long long>(c.pairs),
              c.rounds ? static_cast<double>(c.pairs) / static_cast<double>(c.rounds) : 0.0,
              static_cast<long long>(c.incomplete_rounds), static_cast<long long>(c.unpaired_left),
              static_cast<long long>(c.unpaired_right));
  std::printf("   frames dropped by the driver (sequence gaps) L/R %lld/%lld; emulator frames lost %lld of %lld\n",
              static_cast<long long>(a.lost), static_cast<long long>(b.lost), static_cast<long long>(e.frames_lost),
              static_cast<long long>(e.frames_filled + e.frames_lost));
  std::printf("   frames left unread by the rounds (superseded) L/R %lld/%lld; session dropped_left/right %lld/%lld\n",
              static_cast<long long>(a.superseded), static_cast<long long>(b.superseded),
              static_cast<long long>(c.dropped_left), static_cast<long long>(c.dropped_right));
  std::lock_guard<std::mutex> l(seen.m);
  std::printf("   left-right skew p50 %.2f ms, p99 %.2f ms, max %.2f ms\n", pct(seen.skew_ms, 50), pct(seen.skew_ms, 99),
              pct(seen.skew_ms, 100));
  std::printf("   buffer timestamp -> pairReady p50 %.2f ms, p99 %.2f ms\n", pct(seen.delivery_ms, 50),
              pct(seen.delivery_ms, 99));
  std::printf("   grabber CPU per frame %.3f ms (YUYV -> BGR included; emulator rendering %.3f ms/frame subtracted)\n",
              frames > 0 ? (a.cpu_s + b.cpu_s - e.fill_cpu_s) / frames * 1e3 : 0.0,
              e.frames_filled ? e.fill_cpu_s / static_cast<double>(e.frames_filled) * 1e3 : 0.0);
}

void blocking_run(int fps, double seconds) {
  Rig rig(fps);
  std::vector<double> lat[2];
  std::int64_t errors[2] = {0, 0};
  std::atomic<bool> stop{false};
  auto run = [&](V4l2Camera* cam, int i) {
    if (Status s = cam->open(); !s) {
      std::fprintf(stderr, "%s\n", s.error().c_str());
      return;
    }
    while (!stop.load()) {
      auto f = cam->grab(0.5);
      const double now = rig.clock->now_s();
      if (!f) {
        ++errors[i];
        continue;
      }
      lat[i].push_back((now - f->time_s) * 1e3);
    }
    cam->close();
  };
  std::thread tl(run, rig.left.get(), 0), tr(run, rig.right.get(), 1);
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  stop = true;
  tl.join();
  tr.join();
  const V4l2Stats a = rig.left->stats(), b = rig.right->stats();
  const EmulatorStats e = rig.emu->total_stats();
  std::vector<double> all = lat[0];
  all.insert(all.end(), lat[1].begin(), lat[1].end());
  const double frames = static_cast<double>(a.frames + b.frames);
  std::printf("B. consumer blocking in grab(), %d Hz, %.0f s: frames L/R %lld/%lld (%.2f Hz each), errors %lld/%lld\n", fps,
              seconds, static_cast<long long>(a.frames), static_cast<long long>(b.frames), frames / 2.0 / seconds,
              static_cast<long long>(errors[0]), static_cast<long long>(errors[1]));
  std::printf("   frames dropped by the driver L/R %lld/%lld, superseded %lld/%lld\n", static_cast<long long>(a.lost),
              static_cast<long long>(b.lost), static_cast<long long>(a.superseded), static_cast<long long>(b.superseded));
  std::printf("   buffer timestamp -> grab() returns p50 %.3f ms, p99 %.3f ms, max %.3f ms\n", pct(all, 50), pct(all, 99),
              pct(all, 100));
  std::printf("   grabber CPU per frame %.3f ms (YUYV -> BGR included, emulator rendering subtracted)\n",
              frames > 0 ? (a.cpu_s + b.cpu_s - e.fill_cpu_s) / frames * 1e3 : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 60.0;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--seconds") == 0 && i + 1 < argc) seconds = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: bench_v4l2 [--seconds S]\n");
      return 2;
    }
  }
  if (!(seconds > 0)) seconds = 60.0;
  QCoreApplication app(argc, argv);
  for (int fps : {30, 60}) {
    session_run(fps, seconds);
    blocking_run(fps, seconds);
  }
  return 0;
}
