// Record and replay on this machine (issue 11's benchmarks; figures in docs/session-format.md).
// Not run by ctest; never while anything else runs.
//
//   bench_session record  [--seconds S=60] [--codec HFYU|FFV1] [--out DIR]
//       the simulated rig at 30 Hz with the live pipeline tracking the tool AND the recorder
//       running, as in the workstation: pairs captured / written / dropped, encode time per
//       pair, bytes per second on disk, RSS every 10 s.
//   bench_session max     [--seconds S=10] [--codec HFYU|FFV1]
//       the recorder alone fed as fast as it writes (pre-rendered rig pairs): the most pairs
//       per second it sustains, bytes per pair.
//   bench_session replay  DIR [--seconds S=0 (whole session)]
//       SessionPlayer as fast as possible with no consumer (decode rate, pairs/s), then at 1x
//       (timing error of each pair against its recorded time: p50/p99/max, late pairs), RSS
//       every 10 s; the RSS before and after opening the session.
//   bench_session long    --minutes M --out DIR
//       writes a session M minutes long with 1 kHz force and one 320x240 pair every 10 s:
//       an hour's force table for the replay's memory figure without an hour of video.
//   bench_session replay  DIR --fast-only    (as above, without the 1x run)
//       --spin-ms X (default 3), --decoder-nice N (default 5): SessionPlayerOptions.
//       Both also print the RSS with the whole force table loaded, as the reader held it
//       before force.csv was streamed.
#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <acquisition/session_player.h>
#include <acquisition/session_recorder.h>
#include <pipeline/live_pipeline.h>
#include <pipeline/process_memory.h>
#include <pipeline/recording.h>
#include <tracking/calibration_io.h>
#include <hal/session/session_writer.h>

#include <opencv2/core.hpp>

#include <QCoreApplication>

#include <atomic>
#include <chrono>
#include <clocale>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <unistd.h>

using namespace palpation;
namespace fs = std::filesystem;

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

std::string scratch(const std::string& what) {
  return (fs::temp_directory_path() / ("bench_session_" + what + "_" + std::to_string(::getpid()))).string();
}

acquisition::DeviceSelection sim_selection() {
  acquisition::DeviceSelection sel;
  sel.sim.fps = 1.0 / 0.030;  // as the workstation's simulated cameras
  return sel;
}

int run_record(int argc, char** argv) {
  const double seconds = std::atof(arg(argc, argv, "--seconds", "60"));
  const std::string codec = arg(argc, argv, "--codec", "HFYU");
  const std::string dir = arg(argc, argv, "--out", scratch("record").c_str());
  auto calib = tracking::load_calibration(std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml");
  auto clock = std::make_shared<MonotonicClock>();
  const auto sel = sim_selection();
  auto devices = acquisition::make_rig_devices(sel, clock);
  if (!calib || !devices) {
    std::fprintf(stderr, "bench_session: %s\n", !calib ? calib.error().c_str() : devices.error().c_str());
    return 1;
  }
  const auto rig = devices->sim_rig;
  const double lap_s = rig->duration_s();
  auto yaml = pipeline::recording_calibration_yaml("", *devices);
  auto meta = pipeline::recording_metadata(sel, *devices);
  acquisition::SessionRecorderOptions ro;
  ro.codec = codec;
  auto recorder = acquisition::SessionRecorder::start(dir, meta, yaml ? *yaml : "", ro, clock);
  if (!recorder) {
    std::fprintf(stderr, "bench_session: %s\n", recorder.error().c_str());
    return 1;
  }
  pipeline::LivePipelineOptions po;
  po.palpation.analysis.contrast.homogeneous_cv = -1;
  pipeline::LivePipeline live(*calib, clock, po);
  acquisition::CaptureSession session(std::move(devices->devices), clock);
  pipeline::LivePipeline* p = &live;
  QObject::connect(&session, &acquisition::CaptureSession::pairReady, p,
                   [p](const hal::StereoPair& pair) { p->submit_pair(pair); }, Qt::DirectConnection);
  QObject::connect(&session, &acquisition::CaptureSession::forceSamples, p,
                   [p](const std::vector<hal::ForceSample>& s) { p->submit_force(s); }, Qt::DirectConnection);
  const auto connections = pipeline::connect_recorder(session, **recorder);
  const auto t0 = rig->tool_truth(0.0);
  std::printf("bench_session record: %.0f s, codec %s, simulated rig at %.1f Hz with the live pipeline tracking, "
              "load average %s\n",
              seconds, codec.c_str(), sel.sim.fps, loadavg().c_str());
  live.request_click({t0.left_px.x, t0.left_px.y}, 0.0);
  session.start_capturing();
  const double start = clock->now_s();
  double next_rss = start + 10.0;
  int lap = 0;
  while (clock->now_s() - start < seconds) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const double now = clock->now_s();
    if (static_cast<int>((now - start) / lap_s) > lap) {  // the rig loops: click the tool again
      lap = static_cast<int>((now - start) / lap_s);
      live.request_click({t0.left_px.x, t0.left_px.y}, lap * lap_s);
    }
    if (now >= next_rss) {
      const auto st = (*recorder)->stats();
      std::printf("  t %6.0f s  RSS %7.1f MB  written %lld  dropped %lld  pending %lld  on disk %llu MB\n", now - start,
                  pipeline::resident_memory_mb(), static_cast<long long>(st.pairs_written),
                  static_cast<long long>(st.pairs_dropped), static_cast<long long>(st.pending_pairs),
                  static_cast<unsigned long long>(st.bytes_on_disk >> 20));
      std::fflush(stdout);
      next_rss += 10.0;
    }
  }
  session.stop_capturing();
  for (const auto& c : connections) QObject::disconnect(c);
  const Status closed = (*recorder)->stop();
  (void)live.finish();
  const auto st = (*recorder)->stats();
  const auto c = session.counters();
  const auto ls = live.stats();
  std::printf("capture: pairs %lld, dropped by the grabbers L/R %lld/%lld\n", static_cast<long long>(c.pairs),
              static_cast<long long>(c.dropped_left), static_cast<long long>(c.dropped_right));
  std::printf("recorder: received %lld, written %lld, DROPPED %lld, force samples %lld, encode p50 %.2f ms/pair, "
              "%.1f pairs/s held, %.1f MB/s on disk (%llu MB)%s\n",
              static_cast<long long>(st.pairs_received), static_cast<long long>(st.pairs_written),
              static_cast<long long>(st.pairs_dropped), static_cast<long long>(st.force_samples_written), st.encode_ms_p50,
              static_cast<double>(st.pairs_written) / st.elapsed_s,
              static_cast<double>(st.bytes_on_disk) / st.elapsed_s / 1e6,
              static_cast<unsigned long long>(st.bytes_on_disk >> 20), closed ? "" : (" ERROR " + closed.error()).c_str());
  std::printf("pipeline: processed %lld, skipped %lld, tracked ok %lld of %lld while tracking\n",
              static_cast<long long>(ls.pairs_processed), static_cast<long long>(ls.pairs_skipped),
              static_cast<long long>(ls.pairs_tracked_ok), static_cast<long long>(ls.pairs_while_tracking));
  std::printf("session: %s (load average at the end %s)\n", dir.c_str(), loadavg().c_str());
  return closed ? 0 : 1;
}

int run_max(int argc, char** argv) {
  const double seconds = std::atof(arg(argc, argv, "--seconds", "10"));
  const std::string codec = arg(argc, argv, "--codec", "HFYU");
  auto rig = hal::sim::SimRig::create(sim_selection().sim);
  if (!rig) {
    std::fprintf(stderr, "bench_session: %s\n", rig.error().c_str());
    return 1;
  }
  // 30 rendered pairs, fed round and round (the renderer would otherwise be what is measured).
  std::vector<hal::StereoPair> pairs;
  for (int i = 0; i < 30; ++i) {
    hal::StereoPair p;
    p.index = i;
    (*rig)->render(i, p.left.image, p.right.image);
    pairs.push_back(std::move(p));
  }
  const std::string dir = scratch("max_" + codec);
  hal::session::SessionMetadata meta;
  meta.left_camera = meta.right_camera = "sim";
  acquisition::SessionRecorderOptions ro;
  ro.codec = codec;
  ro.max_pending_pairs = 4;
  auto clock = std::make_shared<MonotonicClock>();
  auto recorder = acquisition::SessionRecorder::start(dir, meta, "", ro, clock);
  if (!recorder) {
    std::fprintf(stderr, "bench_session: %s\n", recorder.error().c_str());
    return 1;
  }
  std::printf("bench_session max: %.0f s, codec %s, load average %s\n", seconds, codec.c_str(), loadavg().c_str());
  const double start = clock->now_s();
  std::int64_t n = 0;
  while (clock->now_s() - start < seconds) {
    if ((*recorder)->stats().pending_pairs >= 2) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      continue;
    }
    auto p = pairs[static_cast<std::size_t>(n % 30)];
    p.index = n;
    p.left.index = p.right.index = n;
    p.left.time_s = p.right.time_s = static_cast<double>(n) / 30.0;
    (*recorder)->submit_pair(p);
    ++n;
  }
  (void)(*recorder)->stop();
  const auto st = (*recorder)->stats();
  std::printf("recorder alone: %.1f pairs/s sustained (%lld written, %lld dropped), encode p50 %.2f ms/pair, "
              "%.0f KB/pair on disk (%.1f MB/s at 30 Hz)\n",
              static_cast<double>(st.pairs_written) / st.elapsed_s, static_cast<long long>(st.pairs_written),
              static_cast<long long>(st.pairs_dropped), st.encode_ms_p50,
              static_cast<double>(st.bytes_on_disk) / static_cast<double>(std::max<std::int64_t>(st.pairs_written, 1)) / 1e3,
              static_cast<double>(st.bytes_on_disk) / static_cast<double>(std::max<std::int64_t>(st.pairs_written, 1)) * 30 / 1e6);
  fs::remove_all(dir);
  return 0;
}

int run_replay(int argc, char** argv) {
  if (argc < 3 || argv[2][0] == '-') {
    std::fprintf(stderr, "bench_session replay DIR [--seconds S]\n");
    return 2;
  }
  const std::string dir = argv[2];
  const double seconds = std::atof(arg(argc, argv, "--seconds", "0"));
  bool fast_only = false;
  for (int i = 3; i < argc; ++i) fast_only = fast_only || std::strcmp(argv[i], "--fast-only") == 0;
  auto clock = std::make_shared<MonotonicClock>();
  const double rss_before_open = pipeline::resident_memory_mb();
  auto session = hal::session::SessionReader::open(dir);
  if (!session) {
    std::fprintf(stderr, "bench_session: %s\n", session.error().c_str());
    return 1;
  }
  std::printf("opened: RSS %.1f MB before, %.1f MB after (%lld force samples in %zu blocks, %zu pairs)\n",
              rss_before_open, pipeline::resident_memory_mb(), static_cast<long long>((*session)->force_count()),
              (*session)->force_blocks().size(), (*session)->frames().size());
  const auto& frames = (*session)->frames();
  std::int64_t last = static_cast<std::int64_t>(frames.size()) - 1;
  if (seconds > 0)
    while (last > 0 && frames[static_cast<std::size_t>(last)].t_left_s - frames.front().t_left_s > seconds) --last;
  std::printf("bench_session replay: %s, %lld pairs (%s, %dx%d), load average %s\n", dir.c_str(),
              static_cast<long long>(last + 1), (*session)->metadata().video.codec.c_str(),
              (*session)->metadata().video.width, (*session)->metadata().video.height, loadavg().c_str());
  {
    // For comparison: the whole force table in memory, as the reader held it before it streamed.
    auto all = (*session)->load_force();
    std::printf("for comparison, the whole force table loaded: RSS %.1f MB (%s)\n", pipeline::resident_memory_mb(),
                all ? (std::to_string(all->size()) + " samples").c_str() : all.error().c_str());
  }
  std::printf("after releasing it: RSS %.1f MB\n", pipeline::resident_memory_mb());
  for (const bool fast : {true, false}) {
    if (!fast && fast_only) break;
    acquisition::SessionPlayerOptions o;
    o.as_fast = fast;
    o.start_paused = true;
    o.spin_before_due_s = std::atof(arg(argc, argv, "--spin-ms", "3")) / 1000.0;
    o.decoder_nice = std::atoi(arg(argc, argv, "--decoder-nice", "5"));
    o.last_position = last;
    acquisition::SessionPlayer player(*session, o, clock);
    std::atomic<std::int64_t> count{0};
    // Where the late pairs are (position, lateness against the first pair's anchor).
    std::vector<std::pair<double, std::int64_t>> lateness;
    double anchor_clock = -1, anchor_t = 0;
    QObject::connect(&player, &acquisition::SessionPlayer::pairReady, &player,
                     [&](const hal::StereoPair& pair) {
                       const double now = clock->now_s();
                       if (anchor_clock < 0) {
                         anchor_clock = now;
                         anchor_t = std::max(pair.left.time_s, pair.right.time_s);
                       }
                       if (!fast)
                         lateness.push_back({(now - anchor_clock) - (std::max(pair.left.time_s, pair.right.time_s) - anchor_t),
                                             count.load()});
                       ++count;
                     },
                     Qt::DirectConnection);
    const double t0 = clock->now_s();
    player.play();
    double next_rss = t0 + 10.0;
    while (!player.wait_until_finished(0.2)) {
      if (clock->now_s() >= next_rss) {
        std::printf("  t %6.0f s  RSS %7.1f MB  pairs %lld\n", clock->now_s() - t0, pipeline::resident_memory_mb(),
                    static_cast<long long>(count.load()));
        std::fflush(stdout);
        next_rss += 10.0;
      }
    }
    const double wall = clock->now_s() - t0;
    const auto s = player.stats();
    if (fast) {
      std::printf("as fast as possible: %lld pairs in %.2f s = %.1f pairs/s (decode p50 %.2f ms per frame and eye), "
                  "RSS %.1f MB\n",
                  static_cast<long long>(s.pairs_emitted), wall, static_cast<double>(s.pairs_emitted) / wall,
                  s.decode_ms_p50, pipeline::resident_memory_mb());
    } else {
      std::printf("1x (spin %.1f ms, decoder nice +%d): %lld pairs in %.2f s (recorded span %.2f s); timing error p50 %.3f ms, p99 %.3f ms, max %.3f ms; "
                  "late (> 1 ms) %lld, resyncs %lld; RSS %.1f MB\n",
                  o.spin_before_due_s * 1000.0, o.decoder_nice, static_cast<long long>(s.pairs_emitted), wall,
                  frames[static_cast<std::size_t>(last)].time_s() - frames.front().time_s(), s.timing_error_p50_ms,
                  s.timing_error_p99_ms, s.timing_error_max_ms, static_cast<long long>(s.late_pairs),
                  static_cast<long long>(s.resyncs), pipeline::resident_memory_mb());
      // The first pairs more than 1 ms late, against the first pair (before any resync).
      int shown = 0;
      for (const auto& [late_s, pos] : lateness)
        if (late_s > 0.001 && shown++ < 5) std::printf("  late: pair %lld by %.1f ms\n", static_cast<long long>(pos), late_s * 1e3);
    }
    std::fflush(stdout);
  }
  std::printf("load average at the end %s\n", loadavg().c_str());
  return 0;
}

// A long session for the memory figure: force at 1 kHz, a noise pair every 10 s.
int run_long(int argc, char** argv) {
  const double minutes = std::atof(arg(argc, argv, "--minutes", "60"));
  const std::string dir = arg(argc, argv, "--out", "");
  if (dir.empty() || !(minutes > 0)) {
    std::fprintf(stderr, "bench_session long --minutes M --out DIR\n");
    return 2;
  }
  hal::session::SessionWriterOptions o;
  o.metadata.fps = 0.1;
  o.metadata.force_rate_hz = 1000.0;
  o.metadata.left_camera = o.metadata.right_camera = "bench:noise";
  o.metadata.force_sensor = "bench:synthetic";
  o.metadata.video.width = 320;
  o.metadata.video.height = 240;
  o.metadata.video.codec = "HFYU";
  auto w = hal::session::SessionWriter::create(dir, o);
  if (!w) {
    std::fprintf(stderr, "bench_session: %s\n", w.error().c_str());
    return 1;
  }
  const auto pairs = static_cast<std::int64_t>(minutes * 6.0);
  std::uint64_t serial = 0;
  cv::RNG rng(7);
  for (std::int64_t k = 0; k < pairs; ++k) {
    hal::StereoPair p;
    p.index = k;
    for (hal::Frame* f : {&p.left, &p.right}) {
      f->image.create(240, 320, CV_8UC3);
      rng.fill(f->image, cv::RNG::UNIFORM, 0, 256);
      f->time_s = 10.0 * static_cast<double>(k);
      f->index = k;
    }
    p.left.source = hal::SourceId::Left;
    p.right.source = hal::SourceId::Right;
    std::vector<hal::ForceSample> force;
    while (static_cast<double>(serial) / 1000.0 <= p.left.time_s + 9.999) {
      hal::ForceSample s;
      s.serial = serial;
      s.time_s = static_cast<double>(serial) / 1000.0;
      for (int i = 0; i < 4; ++i) s.wavelength_nm[static_cast<std::size_t>(i)] = 1535.0 + 5.0 * i + 1e-4 * rng.uniform(0.0, 1.0);
      s.fx_n = rng.uniform(-1.0, 1.0);
      s.fy_n = rng.uniform(-1.0, 1.0);
      s.f_n = std::hypot(s.fx_n, s.fy_n);
      s.force_valid = true;
      force.push_back(s);
      ++serial;
      if (static_cast<double>(serial) / 1000.0 > p.left.time_s + 0.0005 && !p.force) p.force = s;
    }
    if (Status st = (*w)->write_force(force); !st) {
      std::fprintf(stderr, "bench_session: %s\n", st.error().c_str());
      return 1;
    }
    if (Status st = (*w)->write_pair(p); !st) {
      std::fprintf(stderr, "bench_session: %s\n", st.error().c_str());
      return 1;
    }
  }
  if (Status st = (*w)->close(); !st) {
    std::fprintf(stderr, "bench_session: %s\n", st.error().c_str());
    return 1;
  }
  std::printf("wrote %s: %lld pairs, %llu force samples (%.0f min)\n", dir.c_str(), static_cast<long long>(pairs),
              static_cast<unsigned long long>(serial), minutes);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int qt_argc = 1;
  QCoreApplication app(qt_argc, argv);
  std::setlocale(LC_NUMERIC, "C");  // Qt adopted the user's locale
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "record") return run_record(argc, argv);
  if (mode == "max") return run_max(argc, argv);
  if (mode == "replay") return run_replay(argc, argv);
  if (mode == "long") return run_long(argc, argv);
  std::fprintf(stderr, "usage: bench_session record|max|replay|long ... (see the source's header)\n");
  return 2;
}
