#pragma once
// Command line of `palpation-workstation` (Qt's own options such as -platform are taken by
// QApplication first). Devices are named as everywhere else (acquisition/device_factory.h).

#include <acquisition/device_factory.h>
#include <core/result.h>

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
  bool print_stats = false;              // print the capture counters on exit (key=value)
  bool help = false;
};

Result<WorkstationOptions> parse_workstation_options(const std::vector<std::string>& args);
std::string workstation_usage();

}  // namespace palpation::gui
