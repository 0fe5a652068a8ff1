// palpation record: records a session from the devices (the simulated rig by default) for
// --seconds of real time through the workstation's recorder (own thread, HuffYUV, 0.5 s
// segments, drops counted, never blocking the grabbers).
#include "cli/commands.h"
#include "cli/qt_app.h"

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <acquisition/session_recorder.h>
#include <pipeline/device_options.h>
#include <pipeline/recording.h>
#include <pipeline/track_csv.h>

#include <QCoreApplication>

#include <algorithm>
#include <chrono>
#include <clocale>
#include <csignal>
#include <memory>
#include <mutex>
#include <ostream>
#include <thread>

namespace palpation::cli {
namespace {

const std::vector<OptionSpec>& specs() {
  static const std::vector<OptionSpec> s = [] {
    auto v = pipeline::device_option_specs("left", "right");
    const std::vector<OptionSpec> own = {
        {"seconds", "S", "how long to record, in seconds of real time (0 < S <= 86400)", true},
        {"out", "DIR", "the session folder to create (must not exist, or be empty)", true},
        {"codec", "HFYU|FFV1", "lossless video codec (default HFYU: ~10x cheaper to encode than FFV1, ~25 % larger)", false},
        {"calib", "FILE", "stereo calibration to copy in (default: the simulated rig's own; none for other devices)", false},
        {"progress", "", "print a progress line (key=value) every 0.25 s", false},
    };
    v.insert(v.end(), own.begin(), own.end());
    return v;
  }();
  return s;
}


std::string progress_line(const acquisition::RecorderStats& s) {
  return "t_s=" + pipeline::format_fixed(s.elapsed_s, 2) + " pairs=" + std::to_string(s.pairs_received) +
         " written=" + std::to_string(s.pairs_written) + " dropped=" + std::to_string(s.pairs_dropped) +
         " force=" + std::to_string(s.force_samples_written) + " bytes=" + std::to_string(s.bytes_on_disk);
}

volatile std::sig_atomic_t g_interrupted = 0;
void on_interrupt(int) { g_interrupted = 1; }

}  // namespace

int run_record(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "[--left NAME --right NAME --force NAME] [--scenario S --tumor T --seed N --sim-seconds X] --seconds S "
      "[--codec HFYU|FFV1] [--calib FILE] [--progress] --out DIR";
  auto args = Args::parse(argv, specs());
  if (!args) {
    err << "palpation record: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("record", synopsis,
                 "Records a session folder (docs/session-format.md) from the devices: both eyes lossless in 0.5 s\n"
                 "segments, frames.csv, force.csv with every interrogator sample, session.json, calibration.yaml and\n"
                 "events.csv. The encoder runs on its own thread: when it falls behind, pairs are dropped and counted\n"
                 "(never the grabbers delayed). A killed recording keeps all but about the last half second\n"
                 "(palpation info DIR shows it as truncated). Ctrl-C stops cleanly. Device options as for palpation live.",
                 specs());
    return 0;
  }
  const auto fail = [&](const std::string& msg, int code) {
    err << "palpation record: " << msg << "\n";
    return code;
  };
  if (!args->positional().empty()) return fail("unexpected argument '" + args->positional().front() + "'", 2);
  auto selection = pipeline::parse_device_selection(*args, "left", "right");
  if (!selection) return fail(selection.error(), 2);
  auto seconds = args->get_double("seconds", 0.0, 1e-3, 86400.0);
  if (!seconds) return fail(seconds.error(), 2);
  const std::string codec = args->get_or("codec", "HFYU");
  if (codec != "HFYU" && codec != "FFV1") return fail("--codec " + codec + ": use HFYU or FFV1", 2);
  const std::string dir = *args->get("out");

  const auto app = core_app_if_none();  // Qt wants one for its threads

  auto clock = std::make_shared<MonotonicClock>();
  auto devices = acquisition::make_rig_devices(*selection, clock);
  if (!devices) return fail(devices.error(), 2);
  auto calib = pipeline::recording_calibration_yaml(args->get_or("calib", ""), *devices);
  if (!calib) return fail(calib.error(), 2);
  auto meta = pipeline::recording_metadata(*selection, *devices);
  acquisition::SessionRecorderOptions ro;
  ro.codec = codec;
  auto recorder = acquisition::SessionRecorder::start(dir, meta, *calib, ro, clock);
  if (!recorder) return fail("--out " + recorder.error(), 2);

  acquisition::CaptureSession session(std::move(devices->devices), clock);
  const auto connections = pipeline::connect_recorder(session, **recorder);
  // Device problems (an interrogator that cannot be opened, an unplug) go to events.csv; the
  // distinct ones are also said on stderr at the end, so "0 force samples" comes with its reason.
  std::mutex problems_mutex;
  std::vector<std::string> problems;
  const auto problem_connection = QObject::connect(
      &session, &acquisition::CaptureSession::deviceStatusChanged, &session,
      [&](acquisition::CaptureThread, const QString& message) {
        if (message.isEmpty()) return;
        std::lock_guard<std::mutex> lock(problems_mutex);
        const std::string m = message.toStdString();
        if (problems.size() < 10 && std::find(problems.begin(), problems.end(), m) == problems.end()) problems.push_back(m);
      },
      Qt::DirectConnection);
  g_interrupted = 0;
  auto old_int = std::signal(SIGINT, on_interrupt);
  auto old_term = std::signal(SIGTERM, on_interrupt);
  session.start_capturing();
  const double end_s = clock->now_s() + *seconds;
  const bool progress = args->flag("progress");
  double next_progress = clock->now_s();
  std::string stopped_by_itself;
  while (clock->now_s() < end_s && !g_interrupted) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const auto st = (*recorder)->stats();
    if (!st.recording) {
      stopped_by_itself = st.stop_reason;
      break;
    }
    if (progress && clock->now_s() >= next_progress) {
      out << progress_line(st) << std::endl;  // flushed: a parent reading the pipe sees it now
      next_progress += 0.25;
    }
  }
  session.stop_capturing();
  for (const auto& c : connections) QObject::disconnect(c);
  QObject::disconnect(problem_connection);
  const Status closed = (*recorder)->stop();
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  const auto st = (*recorder)->stats();
  const auto counters = session.counters();
  if (progress) out << progress_line(st) << std::endl;
  out << st.pairs_written << " pairs, " << st.force_samples_written << " force samples, " << st.pairs_dropped
      << " dropped by the recorder, " << counters.dropped_left << "/" << counters.dropped_right
      << " frames skipped or lost by the grabbers (device index gaps), " << (st.bytes_on_disk >> 20) << " MB in " << pipeline::format_fixed(st.elapsed_s, 2)
      << " s -> " << dir << "\n";
  {
    std::lock_guard<std::mutex> lock(problems_mutex);
    for (const auto& p : problems) err << "palpation record: " << p << "\n";
  }
  // A device that is still failing (e.g. a camera that could not be opened) says why.
  std::string device_problems;
  for (auto t : {acquisition::CaptureThread::Left, acquisition::CaptureThread::Right, acquisition::CaptureThread::Force}) {
    const QString m = session.device_status(t);
    if (!m.isEmpty()) device_problems += "; " + m.toStdString();
  }
  if (!stopped_by_itself.empty()) return fail(stopped_by_itself + device_problems, 1);
  if (!closed) return fail(closed.error() + device_problems, 1);
  return 0;
}

}  // namespace palpation::cli
