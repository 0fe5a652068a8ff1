#pragma once
// The device and simulated-rig options, the same for `palpation-workstation` and
// `palpation live` (design.md "Interfaces"): --camera-left/--camera-right/--force NAME and
// --scenario/--tumor/--seed/--sim-seconds/--target-force for the simulated rig.

#include <acquisition/device_factory.h>
#include <core/result.h>
#include <hal/v4l2_camera.h>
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

// `palpation devices` and the workstation's device dialog: the V4L2 capture devices found, as
// text (says "no video capture devices found" when there are none) or as JSON.
std::string v4l2_listing_text(const hal::V4l2Listing& listing);
std::string v4l2_listing_json(const hal::V4l2Listing& listing);
// The camera name to give for a listed device: v4l2:serial=S when it has a serial (stable across
// boots and ports), else its by-id link, else its path.
std::string camera_name_for(const hal::V4l2DeviceInfo& device);

}  // namespace palpation::pipeline
