#include "cli/commands.h"

#include <functional>
#include <ostream>

namespace palpation::cli {
namespace {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const CommandArgs&, std::ostream&, std::ostream&);
};

const Command kCommands[] = {
    {"simulate", "write a simulated rig scenario (phantom, lung, stage) as a session folder", run_simulate},
    {"calibrate", "stereo-calibrate the endoscope from chessboard image pairs", run_calibrate},
    {"track", "track the tool tip in 3-D through a session or stereo video", run_track},
    {"analyze", "palpation events, Hunt-Crossley fits, stiff/soft grouping and the stiffness map", run_analyze},
    {"live", "the live pipeline headless: track from a click, presses as they end, the growing map", run_live},
    {"surface", "lung-surface landmark tracking and lateral strain", run_surface},
    {"record", "record a session from the configured devices", run_record},
    {"replay", "replay a recorded session through the pipeline", run_replay},
    {"import", "make a session from plain stereo videos or image sequences (+ force.csv, calibration)", run_import},
    {"export", "cut a time range out of a session into a new session", run_export},
    {"info", "print what a session folder holds", run_info},
    {"devices", "list cameras and force sensors", run_devices},
    {"force-calibrate", "fit the FBG force calibration against a reference sensor", run_force_calibrate},
    {"time-calibrate", "estimate the camera-to-force clock offset from a session of presses", run_time_calibrate},
};

void overview(std::ostream& out) {
  out << "usage: palpation <command> [options]   (palpation <command> --help for each)\n\ncommands:\n";
  for (const auto& c : kCommands) {
    std::string n = c.name;
    out << "  " << n << std::string(n.size() < 18 ? 18 - n.size() : 1, ' ') << c.summary << "\n";
  }
}

}  // namespace

int run_main(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  if (argv.empty() || argv[0] == "--help" || argv[0] == "-h" || argv[0] == "help") {
    overview(argv.empty() ? err : out);
    return argv.empty() ? 2 : 0;
  }
  if (argv[0] == "--version") {
    out << "palpation " << PALPATION_VERSION << "\n";
    return 0;
  }
  for (const auto& c : kCommands) {
    if (argv[0] == c.name) return c.run(CommandArgs(argv.begin() + 1, argv.end()), out, err);
  }
  err << "palpation: unknown command '" << argv[0] << "' (try palpation --help)\n";
  return 2;
}

}  // namespace palpation::cli
