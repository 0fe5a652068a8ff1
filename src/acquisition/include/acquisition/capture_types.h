#pragma once
// Vocabulary of the capture session (thesis 2.2, fig. 2.9-2.11): which thread, in which
// state, the options of a capture run and the counters it exposes.

#include <cstdint>
#include <limits>

namespace palpation::acquisition {

// The six states of a capture thread (thesis fig. 2.11).
enum class ThreadState {
  Initialised,  // constructed, device not opened yet (after "GUI initialised")
  Ready,        // Start Capturing: device opened, thread about to wait for the first round
  Running,      // grabbing a frame / reading the interrogator, storing it
  Waiting,      // waiting for the next 30 ms timer round
  Blocked,      // waiting for the frame-buffer mutex, or the device failed transiently (timeout)
  Terminated,   // Stop Capturing, or the device failed for good (unplugged, open failed)
};

enum class CaptureThread { Left = 0, Right = 1, Force = 2 };
constexpr int kCaptureThreadCount = 3;

const char* to_string(ThreadState state);
const char* to_string(CaptureThread thread);

struct CaptureOptions {
  double round_period_s = 0.030;        // timer period; a new frame is in the grabber's buffer every ~30 ms (thesis 2.2)
  bool timer_enabled = true;            // false: rounds only through trigger_round() (tests, stepping)
  double grab_timeout_s = 0.25;         // longest wait for one frame; longer is a (transient) device error
  double force_read_timeout_s = 0.10;   // longest wait for at least one interrogator sample
  double max_pair_skew_s = 0.015;       // left and right frames further apart in time than this are not a pair (half a round)
  double force_pairing_wait_s = 0.10;   // a complete pair waits at most this long for force samples past its time
  double max_force_distance_s = 0.05;   // nearest force sample farther than this from the pair: pair carries no force
  double force_history_s = 5.0;         // force samples kept for pairing
};

// Counters of one capture run (reset by Start Capturing). Times in seconds.
struct CaptureCounters {
  std::int64_t rounds = 0;              // timer rounds triggered
  std::int64_t pairs = 0;               // stereo pairs delivered
  std::int64_t late_rounds = 0;         // pairs completed more than one period after their round was triggered
  std::int64_t incomplete_rounds = 0;   // rounds that never got both eyes (an eye was still busy or failed)
  std::int64_t unpaired_left = 0;       // frames discarded: no right frame within max_pair_skew_s
  std::int64_t unpaired_right = 0;
  std::int64_t dropped_left = 0;        // frames the left device produced that we never saw (index gaps)
  std::int64_t dropped_right = 0;
  std::int64_t force_samples = 0;       // interrogator samples received (every one is kept and emitted)
  std::int64_t force_serial_gaps = 0;   // samples the interrogator numbered but never delivered
  std::int64_t pairs_without_force = 0; // pairs with no force sample within max_force_distance_s
  double skew_last_s = std::numeric_limits<double>::quiet_NaN();     // right - left frame time of the last pair
  double skew_max_abs_s = std::numeric_limits<double>::quiet_NaN();  // largest |skew| so far
  double period_mean_s = std::numeric_limits<double>::quiet_NaN();   // mean time between round triggers
  double period_jitter_rms_s = std::numeric_limits<double>::quiet_NaN();  // RMS of (period - nominal)
  double period_jitter_max_s = std::numeric_limits<double>::quiet_NaN();  // max |period - nominal|
};

}  // namespace palpation::acquisition
