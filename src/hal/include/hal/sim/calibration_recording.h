#pragma once
// A simulated force-calibration recording (issue 15): the simulated rig's FBG tool pressed in
// many directions against a reference force sensor that has its own clock and rate. The tool's
// true calibration is the rig's (FbgSimulator: the pseudo-inverse of its differential
// sensitivity), so a fit must recover it within the noise.

#include <hal/force_calibration.h>
#include <hal/types.h>

#include <cstdint>
#include <vector>

namespace palpation::hal::sim {

struct CalibrationRecordingOptions {
  std::uint64_t seed = 1;
  double seconds = 20.0;
  double fbg_rate_hz = 1000.0;
  double reference_rate_hz = 500.0;
  double reference_offset_s = 0.25;  // t_fbg = t_reference + offset (the reference clock is behind by this)
  double fbg_noise_n = 0.02;         // force-equivalent wavelength noise, as the rig's
  double reference_noise_n = 0.01;   // per axis
  double peak_force_n = 6.0;         // presses up to this, one every 2 s, direction turning 137.5 deg each time
};

struct CalibrationRecording {
  std::vector<ForceSample> fbg;      // as force.csv would hold them (time_s on the FBG clock)
  ReferenceRecording reference;      // time_s on the reference clock
  FbgCalibration truth;
};

CalibrationRecording simulate_calibration_recording(const CalibrationRecordingOptions& options);

// The force.csv columns the calibration reads, from samples.
FbgRecording fbg_recording_from_samples(const std::vector<ForceSample>& samples);

}  // namespace palpation::hal::sim
