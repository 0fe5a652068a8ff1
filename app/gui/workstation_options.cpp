#include "gui/workstation_options.h"

#include "cli/args.h"

namespace palpation::gui {
namespace {

const std::vector<cli::OptionSpec>& specs() {
  static const std::vector<cli::OptionSpec> s = {
      {"camera-left", "NAME", "left camera: sim (default) or a V4L2 path, or a session folder"},
      {"camera-right", "NAME", "right camera: sim (default) or a V4L2 path, or a session folder"},
      {"force", "NAME", "force sensor: sim (default), sm130://HOST[:PORT], usb:VID:PID, a session folder, or none"},
      {"scenario", "NAME", "simulated rig scenario: phantom (default), lung, stage"},
      {"tumor", "SHAPE", "phantom inclusion: oval (default), arbitrary, multi, none"},
      {"seed", "N", "simulated rig seed (default 1)"},
      {"sim-seconds", "S", "length of the simulated run before it loops (default 30)"},
      {"target-force", "N", "target force cue in N (default 8)"},
      {"right-eye-screen", "N", "show the right-eye output full screen on screen N (0-based); off by default"},
      {"no-autostart", "", "do not start capturing on launch"},
      {"screenshot", "FILE", "save a PNG of the window after --screenshot-after seconds, then quit"},
      {"screenshot-after", "S", "seconds before the screenshot (default 3)"},
      {"screenshot-scale", "F", "scale the screenshot by F (0.1-1; below 1 it is saved with an 8-bit palette)"},
      {"quit-after", "S", "quit after S seconds"},
      {"print-stats", "", "print the capture counters (key=value) on exit"},
      {"calib", "FILE", "active stereo calibration for the raw/rectified toggle (default data/calib/sim_rig.yaml)"},
      {"focus", "N", "focus setting to pick from a calibration set"},
      {"rectified", "", "start with rectified views"},
      {"show-stiffness-map", "", "overlay the stiffness map on the right view"},
      {"analyze", "DIR", "analyse this session folder on launch (as Analyze session...)"},
  };
  return s;
}

}  // namespace

std::string workstation_usage() {
  return cli::usage("palpation-workstation", "[options] [Qt options such as -platform offscreen]",
                    "The palpation workstation: live stereo views, force, Start/Stop Capturing. With no devices "
                    "named it runs on the simulated rig (phantom scenario, looped).",
                    specs());
}

Result<WorkstationOptions> parse_workstation_options(const std::vector<std::string>& argv) {
  auto args = cli::Args::parse(argv, specs());
  if (!args) return Error{args.error()};
  WorkstationOptions o;
  if (args->help_requested()) {
    o.help = true;
    return o;
  }
  if (!args->positional().empty()) return Error{"unexpected argument '" + args->positional().front() + "'"};
  o.devices.camera_left = args->get_or("camera-left", "sim");
  o.devices.camera_right = args->get_or("camera-right", "sim");
  o.devices.force = args->get_or("force", "sim");
  auto scenario = hal::sim::parse_scenario(args->get_or("scenario", "phantom"));
  if (!scenario) return Error{"--scenario: " + scenario.error()};
  o.devices.sim.scenario = *scenario;
  auto tumor = hal::sim::parse_tumor(args->get_or("tumor", "oval"));
  if (!tumor) return Error{"--tumor: " + tumor.error()};
  o.devices.sim.tumor = *tumor;
  auto seed = args->get_int("seed", 1, 0, 1LL << 53);
  if (!seed) return Error{seed.error()};
  o.devices.sim.seed = static_cast<std::uint64_t>(*seed);
  auto seconds = args->get_double("sim-seconds", 30.0, 1.0, 3600.0);
  if (!seconds) return Error{seconds.error()};
  o.devices.sim.seconds = *seconds;
  // The Epiphan grabber has a new frame every ~30 ms (thesis 2.2): the simulated cameras run
  // at the capture round rate so a round never waits for a frame that is not there yet.
  o.devices.sim.fps = 1.0 / 0.030;
  auto target = args->get_double("target-force", 8.0, 0.5, 30.0);
  if (!target) return Error{target.error()};
  o.target_force_n = *target;
  o.devices.sim.target_force_n = *target;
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
  o.calibration_file = args->get_or("calib", std::string(PALPATION_SOURCE_DIR) + "/data/calib/sim_rig.yaml");
  if (args->has("focus")) {
    auto focus = args->get_int("focus", 0, 0, 1 << 20);
    if (!focus) return Error{focus.error()};
    o.focus = static_cast<int>(*focus);
  }
  o.rectified = args->flag("rectified");
  o.show_stiffness_map = args->flag("show-stiffness-map");
  o.analyze_session = args->get_or("analyze", "");
  return o;
}

}  // namespace palpation::gui
