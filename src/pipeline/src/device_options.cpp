#include "pipeline/device_options.h"

namespace palpation::pipeline {

std::vector<OptionSpec> device_option_specs(const std::string& left, const std::string& right) {
  return {
      {left, "NAME", "left camera: sim (default) or a V4L2 path, or a session folder"},
      {right, "NAME", "right camera: sim (default) or a V4L2 path, or a session folder"},
      {"force", "NAME", "force sensor: sim (default), sm130://HOST[:PORT], usb:VID:PID[,bus=N,address=N,serial=S], imon-emulator:[OPTIONS], a session folder, or none"},
      {"force-calib", "FILE", "FBG calibration (palpation force-calibrate --out) for an sm130 interrogator; without it: wavelengths only"},
      {"scenario", "NAME", "simulated rig scenario: phantom (default), lung, stage"},
      {"tumor", "SHAPE", "phantom inclusion: oval (default), arbitrary, multi, none"},
      {"seed", "N", "simulated rig seed, 0 .. 2^63-1 (default 1)"},
      {"sim-seconds", "S", "length of the simulated run before it loops (default 30)"},
      {"target-force", "N", "target force in N (default 8): the operator's aim and the cue"},
  };
}

Result<acquisition::DeviceSelection> parse_device_selection(const Args& args, const std::string& left,
                                                            const std::string& right) {
  using R = Result<acquisition::DeviceSelection>;
  acquisition::DeviceSelection d;
  d.camera_left = args.get_or(left, "sim");
  d.camera_right = args.get_or(right, "sim");
  d.force = args.get_or("force", "sim");
  d.force_calib = args.get_or("force-calib", "");
  auto scenario = hal::sim::parse_scenario(args.get_or("scenario", "phantom"));
  if (!scenario) return R::failure("--scenario: " + scenario.error());
  d.sim.scenario = *scenario;
  auto tumor = hal::sim::parse_tumor(args.get_or("tumor", "oval"));
  if (!tumor) return R::failure("--tumor: " + tumor.error());
  d.sim.tumor = *tumor;
  auto seed = args.get_int("seed", 1, 0, kMaxSeed);
  if (!seed) return R::failure(seed.error());
  d.sim.seed = static_cast<std::uint64_t>(*seed);
  auto seconds = args.get_double("sim-seconds", 30.0, 1.0, 3600.0);
  if (!seconds) return R::failure(seconds.error());
  d.sim.seconds = *seconds;
  d.sim.fps = 1.0 / 0.030;
  auto target = args.get_double("target-force", 8.0, 0.5, 30.0);
  if (!target) return R::failure(target.error());
  d.sim.target_force_n = *target;
  return d;
}

}  // namespace palpation::pipeline
