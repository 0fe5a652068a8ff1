#include "gui/workstation_options.h"

#include <pipeline/command_line.h>
#include <pipeline/data_files.h>
#include <pipeline/device_options.h>
#include <pipeline/live_pipeline.h>

namespace palpation::gui {
namespace {

const std::vector<pipeline::OptionSpec>& specs() {
  static const std::vector<pipeline::OptionSpec> s = [] {
    auto v = pipeline::device_option_specs("camera-left", "camera-right");
    const std::vector<pipeline::OptionSpec> own = {
      {"right-eye-screen", "N", "show the right-eye output full screen on screen N (0-based); off by default"},
      {"no-autostart", "", "do not start capturing on launch"},
      {"screenshot", "FILE", "save a PNG of the window after --screenshot-after seconds, then quit"},
      {"screenshot-after", "S", "seconds before the screenshot (default 3)"},
      {"screenshot-scale", "F", "scale the screenshot by F (0.1-1; below 1 it is saved with an 8-bit palette)"},
      {"quit-after", "S", "quit after S seconds"},
      {"print-stats", "", "print the capture and live-pipeline counters and latencies (key=value) on exit"},
      {"calib", "FILE", "active stereo calibration for the raw/rectified toggle (default " +
                             pipeline::default_calibration_file() + ")"},
      {"focus", "N", "focus setting to pick from a calibration set"},
      {"rectified", "", "start with rectified views"},
      {"show-stiffness-map", "", "overlay the stiffness map on the right view"},
      {"analyze", "DIR", "analyse this session folder on launch (as Analyze session...)"},
      {"click", "X,Y@S", "act as a left click at rectified-left pixel (X,Y) on the first pair at or after S s (session clock)"},
      {"live-out", "DIR", "on exit write the live pipeline's track.csv, palpation_log.csv, points.csv, summary.json, map.png"},
      {"safety-max", "N", "force at which the right-eye cue turns red (default 12 N)"},
      {"no-right-eye", "", "do not open the right-eye output window at launch (View > Right-eye output opens it)"},
      {"open-session", "DIR", "open this recorded session for replay on launch (as File > Open session...), paused on its first frame"},
      {"record-dir", "DIR", "folder that Record puts sessions into (default ./sessions)"},
    };
    v.insert(v.end(), own.begin(), own.end());
    return v;
  }();
  return s;
}

}  // namespace

std::string workstation_usage() {
  return pipeline::usage("palpation-workstation", "[options] [Qt options such as -platform offscreen]",
                    "The palpation workstation: live stereo views, force, Start/Stop Capturing. With no devices "
                    "named it runs on the simulated rig (phantom scenario, looped).",
                    specs());
}

Result<WorkstationOptions> parse_workstation_options(const std::vector<std::string>& argv) {
  auto args = pipeline::Args::parse(argv, specs());
  if (!args) return Error{args.error()};
  WorkstationOptions o;
  if (args->help_requested()) {
    o.help = true;
    return o;
  }
  if (!args->positional().empty()) return Error{"unexpected argument '" + args->positional().front() + "'"};
  auto devices = pipeline::parse_device_selection(*args, "camera-left", "camera-right");
  if (!devices) return Error{devices.error()};
  o.devices = *devices;
  o.target_force_n = o.devices.sim.target_force_n;
  auto screen = args->get_int("right-eye-screen", -1, 0, 63);
  if (!screen) return Error{screen.error()};
  o.right_eye_screen = static_cast<int>(*screen);
  o.autostart = !args->flag("no-autostart");
  o.screenshot_file = args->get_or("screenshot", "");
  auto after = args->get_double("screenshot-after", 3.0, 0.0, 3600.0);
  if (!after) return Error{after.error()};
  o.screenshot_after_s = *after;
  auto scale = args->get_double("screenshot-scale", 1.0, 0.1, 1.0);
  if (!scale) return Error{scale.error()};
  o.screenshot_scale = *scale;
  auto quit = args->get_double("quit-after", 0.0, 0.0, 1e6);
  if (!quit) return Error{quit.error()};
  o.quit_after_s = *quit;
  o.print_stats = args->flag("print-stats");
  o.calibration_file = args->get_or("calib", pipeline::default_calibration_file());
  if (args->has("focus")) {
    auto focus = args->get_int("focus", 0, 0, 1 << 20);
    if (!focus) return Error{focus.error()};
    o.focus = static_cast<int>(*focus);
  }
  o.rectified = args->flag("rectified");
  o.show_stiffness_map = args->flag("show-stiffness-map");
  o.analyze_session = args->get_or("analyze", "");
  if (auto c = args->get("click")) {
    auto click = pipeline::parse_click_spec(*c);
    if (!click) return Error{click.error()};
    o.click = *click;
  }
  o.live_out = args->get_or("live-out", "");
  o.show_right_eye = !args->flag("no-right-eye");
  auto safety = args->get_double("safety-max", 12.0, 0.5, 100.0);
  if (!safety) return Error{safety.error()};
  o.safety_max_n = *safety;
  o.open_session = args->get_or("open-session", "");
  o.record_folder = args->get_or("record-dir", "sessions");
  return o;
}

}  // namespace palpation::gui
