#pragma once
// Time helpers the device code shares (private to hal).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

namespace palpation::hal {

// now + s on the steady clock; s clamped to [0, 1 h] (an infinite wait is an hour, NaN none),
// so no caller's option can overflow the time point.
inline std::chrono::steady_clock::time_point steady_deadline_after(double s) {
  using Steady = std::chrono::steady_clock;
  const double t = std::isnan(s) ? 0.0 : std::clamp(s, 0.0, 3600.0);
  return Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(t));
}

// CPU time this thread has used, in seconds.
inline double thread_cpu_s() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace palpation::hal
