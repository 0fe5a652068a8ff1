#pragma once
// Core data types that cross every layer: timestamped frames, stereo pairs, force samples.
// Times are seconds on one monotonic clock (the session's); never wall-clock.

#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>

namespace palpation::hal {

enum class SourceId : std::uint8_t { Left = 0, Right = 1, Mono = 2 };
const char* to_string(SourceId id);

// One image from one camera, as the grabber delivered it.
struct Frame {
  cv::Mat image;              // CV_8UC3 BGR (or CV_8UC1 grey), owned
  double time_s = 0.0;        // monotonic capture time
  std::int64_t index = -1;    // device frame counter; gaps mean dropped frames
  SourceId source = SourceId::Mono;
  bool empty() const { return image.empty(); }
};

// One interrogator sample: the four FBG peak wavelengths and the lateral force derived
// from them. `force_valid` is false when the force could not be computed (e.g. a peak
// was lost); fx/fy/f are then NaN, never zero.
struct ForceSample {
  double time_s = 0.0;
  std::uint64_t serial = 0;                // interrogator's own sample counter
  std::array<double, 4> wavelength_nm{};   // FBG peaks 1..4
  double fx_n = 0.0;
  double fy_n = 0.0;
  double f_n = 0.0;                        // |(fx, fy)|
  bool force_valid = false;
  // The interrogator's reading is not trustworthy as a force: a peak at the edge of its scan
  // window, or |f| beyond the calibrated range (saturation). The force is still reported.
  bool out_of_range = false;
};

// Left and right frames of one capture round, with the force sample nearest in time.
struct StereoPair {
  std::int64_t index = -1;   // round counter
  Frame left;
  Frame right;
  std::optional<ForceSample> force;  // nearest sample; empty when none was available
  double skew_s() const { return right.time_s - left.time_s; }
  double time_s() const { return 0.5 * (left.time_s + right.time_s); }
};

}  // namespace palpation::hal
