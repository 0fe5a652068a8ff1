#pragma once
// Command line of `palpation-workstation` (Qt's own options such as -platform are taken by
// QApplication first). Devices are named as everywhere else (acquisition/device_factory.h).

#include <acquisition/device_factory.h>
#include <core/result.h>
#include <pipeline/live_pipeline.h>

#include <optional>
#include <string>
#include <vector>

namespace palpation::gui {

struct WorkstationOptions {
  acquisition::DeviceSelection devices;  // sim rig by default: phantom scenario, looped
  double target_force_n = 8.0;           // target-force cue (thesis 2.6)
  int right_eye_screen = -1;             // screen for the full-screen right-eye output; -1: off
  bool autostart = true;                 // start capturing at once (a new user sees it move)
  std::string screenshot_file;           // save a PNG of the window after screenshot_after_s, then quit
  double screenshot_after_s = 3.0;
  double screenshot_scale = 1.0;         // < 1: smaller PNG with an 8-bit palette (for docs/)
  double quit_after_s = 0.0;             // > 0: quit after that many seconds
  std::string calibration_file;          // --calib; default pipeline::default_calibration_file()
  std::optional<int> focus;              // --focus: entry of a calibration set
  bool rectified = false;                // --rectified: start with rectified views
  bool show_stiffness_map = false;       // --show-stiffness-map on the right view
  std::string analyze_session;           // --analyze DIR: analyse this session on launch
  bool print_stats = false;              // print the capture and pipeline counters on exit (key=value)
  std::optional<pipeline::ClickSpec> click;  // --click X,Y@S: a scripted left click (rectified px)
  std::string live_out;                  // --live-out DIR: the live pipeline's files on exit
  double safety_max_n = 12.0;            // --safety-max: the right-eye cue turns red
  bool show_right_eye = true;            // open the right-eye output as a window (--no-right-eye: not)
  std::string open_session;              // --open-session DIR: replay this recording
  std::string record_folder = "sessions";  // --record-dir: where Record puts sessions
  bool help = false;
};

Result<WorkstationOptions> parse_workstation_options(const std::vector<std::string>& args);
std::string workstation_usage();

}  // namespace palpation::gui
