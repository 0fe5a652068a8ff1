// palpation live: the workstation's live pipeline without a window (for labs, demos and CI):
// capture (the simulated rig by default) -> rectify -> tool-tip tracker from a scripted click
// -> online presses -> stiffness map, for --seconds of real time, then the pipeline's files.
#include "cli/commands.h"
#include "cli/qt_app.h"

#include <acquisition/capture_session.h>
#include <acquisition/device_factory.h>
#include <pipeline/data_files.h>
#include <pipeline/device_options.h>
#include <pipeline/live_pipeline.h>
#include <stiffness/grouping.h>
#include <tracking/calibration_io.h>

#include <QCoreApplication>

#include <atomic>
#include <clocale>
#include <chrono>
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
        {"click", "X,Y@S", "tool tip at rectified-left pixel (X,Y), applied on the first pair at or after S s", true},
        {"seconds", "S", "how long to run, in seconds of real time (0 < S <= 3600)", true},
        {"out", "DIR", "folder for track.csv, palpation_log.csv, points.csv, summary.json, map.png", true},
        {"calib", "FILE", "stereo calibration (default " + pipeline::default_calibration_file() + ")", false},
        {"focus", "N", "focus setting to pick from a calibration set", false},
        {"safety-max", "N", "force at which the right-eye cue turns red (default 12 N)", false},
        {"print-stats", "", "print the capture and pipeline counters and latencies (key=value)", false},
    };
    v.insert(v.end(), own.begin(), own.end());
    return v;
  }();
  return s;
}

}  // namespace

int run_live(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "[--left NAME --right NAME --force NAME] [--scenario S --tumor T --seed N --sim-seconds X] --click X,Y@S "
      "--seconds S --out DIR";
  auto args = Args::parse(argv, specs());
  if (!args) {
    err << "palpation live: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("live", synopsis,
                 "Runs the workstation's live pipeline headless: tracks the tool tip from the click, finds each press\n"
                 "as it ends, fits and groups it, and writes track.csv (as palpation track), points.csv and\n"
                 "summary.json (as palpation analyze), palpation_log.csv (the force/position rows the online analysis\n"
                 "read, for palpation analyze --log) and map.png. The simulated rig's options mean what they mean for\n"
                 "palpation-workstation and palpation simulate.",
                 specs());
    return 0;
  }
  const auto fail = [&](const std::string& msg, int code) {
    err << "palpation live: " << msg << "\n";
    return code;
  };
  if (!args->positional().empty()) return fail("unexpected argument '" + args->positional().front() + "'", 2);
  auto selection = pipeline::parse_device_selection(*args, "left", "right");
  if (!selection) return fail(selection.error(), 2);
  auto click = pipeline::parse_click_spec(*args->get("click"));
  if (!click) return fail(click.error(), 2);
  auto seconds = args->get_double("seconds", 0.0, 1e-3, 3600.0);
  if (!seconds) return fail(seconds.error(), 2);
  auto safety = args->get_double("safety-max", 12.0, 0.5, 100.0);
  if (!safety) return fail(safety.error(), 2);
  std::optional<int> focus;
  if (args->has("focus")) {
    auto f = args->get_int("focus", 0, 0, 1 << 20);
    if (!f) return fail(f.error(), 2);
    focus = static_cast<int>(*f);
  }
  const std::string calib_path = args->get_or("calib", pipeline::default_calibration_file());
  auto calib = tracking::load_calibration(calib_path, focus);
  if (!calib) return fail("--calib " + calib_path + ": " + calib.error(), 2);

  const auto app = core_app_if_none();  // Qt wants one for its threads

  auto clock = std::make_shared<MonotonicClock>();
  auto devices = acquisition::make_rig_devices(*selection, clock);
  if (!devices) return fail(devices.error(), 2);

  pipeline::LivePipelineOptions po;
  po.output_dir = *args->get("out");
  po.palpation.analysis.segmentation.target_force_n = selection->sim.target_force_n;
  po.palpation.analysis.contrast.homogeneous_cv = -1;  // per-feature default, as palpation analyze
  po.safety_max_n = *safety;
  auto live = std::make_unique<pipeline::LivePipeline>(*calib, clock, po);
  if (Status o = live->output_status(); !o) return fail(o.error(), 2);  // before the run, not after it
  acquisition::CaptureSession session(std::move(devices->devices), clock);

  // The answer to the click arrives from the tracking worker.
  std::mutex click_mutex;
  std::optional<std::pair<bool, std::string>> click_answer;
  QObject::connect(live.get(), &pipeline::LivePipeline::clickFinished, live.get(),
                   [&](bool ok, const QString& msg) {
                     std::lock_guard<std::mutex> lock(click_mutex);
                     click_answer = {ok, msg.toStdString()};
                   },
                   Qt::DirectConnection);
  std::mutex device_mutex;
  std::string device_error;
  QObject::connect(&session, &acquisition::CaptureSession::deviceStatusChanged, &session,
                   [&](acquisition::CaptureThread, const QString& msg) {
                     if (msg.isEmpty()) return;
                     std::lock_guard<std::mutex> lock(device_mutex);
                     device_error = msg.toStdString();
                   },
                   Qt::DirectConnection);
  pipeline::LivePipeline* p = live.get();
  QObject::connect(&session, &acquisition::CaptureSession::pairReady, p,
                   [p](const hal::StereoPair& pair) { p->submit_pair(pair); }, Qt::DirectConnection);
  QObject::connect(&session, &acquisition::CaptureSession::forceSamples, p,
                   [p](const std::vector<hal::ForceSample>& s) { p->submit_force(s); }, Qt::DirectConnection);
  live->request_click(click->px, click->at_time_s);
  session.start_capturing();

  const double end_s = clock->now_s() + *seconds;
  std::string refused;
  while (clock->now_s() < end_s) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::lock_guard<std::mutex> lock(click_mutex);
    if (click_answer && !click_answer->first) {
      refused = click_answer->second;
      break;
    }
  }
  session.stop_capturing();
  const Status finished = live->finish();
  const auto stats = live->stats();
  const auto counters = session.counters();
  if (!refused.empty()) return fail("--click " + *args->get("click") + ": " + refused, 2);
  if (!finished) return fail(finished.error(), 1);
  std::string device_problem;
  {
    std::lock_guard<std::mutex> lock(device_mutex);
    device_problem = device_error;
  }
  {
    std::lock_guard<std::mutex> lock(click_mutex);
    if (!click_answer)
      return fail("--click " + *args->get("click") + ": no pair at or after that time within --seconds" +
                      (device_problem.empty() ? std::string() : " (" + device_problem + ")"),
                  device_problem.empty() ? 2 : 1);
  }
  if (!device_problem.empty()) err << "palpation live: warning: " << device_problem << "\n";
  const auto snap = live->snapshot();
  const auto* a = snap->analysis.get();
  out << stats.pairs_processed << " pairs (" << stats.pairs_tracked_ok << " tracked ok, " << stats.pairs_skipped
      << " skipped); " << (a ? a->points.size() : 0) << " presses; " << (a ? a->message : std::string("no presses found"))
      << "; " << (a ? a->regions.regions.size() : 0) << " regions -> " << po.output_dir << "\n";
  if (args->flag("print-stats")) {
    out << "rounds=" << counters.rounds << "\npairs=" << counters.pairs << "\ndropped_left=" << counters.dropped_left
        << "\ndropped_right=" << counters.dropped_right << "\nforce_samples=" << counters.force_samples << "\n"
        << pipeline::stats_text(stats);
  }
  return 0;
}

}  // namespace palpation::cli
