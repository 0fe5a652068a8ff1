#pragma once
// The device and simulated-rig options, the same for `palpation-workstation` and
// `palpation live` (design.md "Interfaces"): --camera-left/--camera-right/--force NAME and
// --scenario/--tumor/--seed/--sim-seconds/--target-force for the simulated rig.

#include <acquisition/device_factory.h>
#include <core/result.h>
#include <pipeline/command_line.h>

#include <limits>
#include <string>
#include <vector>

namespace palpation::pipeline {

// The simulated rig's seed, the same range for every program and in session.json: 0 .. 2^63-1.
inline constexpr long long kMaxSeed = std::numeric_limits<long long>::max();

// camera_left_option / camera_right_option: the names of the two camera options
// ("camera-left" in the workstation, "left" in `palpation live`).
std::vector<OptionSpec> device_option_specs(const std::string& camera_left_option, const std::string& camera_right_option);

// The selection those options describe; the simulated cameras run at the capture round
// rate (1 / 30 ms), as the Epiphan grabber delivers a new frame every ~30 ms (thesis 2.2).
Result<acquisition::DeviceSelection> parse_device_selection(const Args& args, const std::string& camera_left_option,
                                                            const std::string& camera_right_option);

}  // namespace palpation::pipeline
