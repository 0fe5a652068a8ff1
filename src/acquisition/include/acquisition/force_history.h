#pragma once
// The recent interrogator samples, for pairing a stereo pair with the force sample nearest
// in time (design.md "Acquisition"). Not thread-safe: the session guards it with a mutex.

#include <hal/types.h>

#include <cstddef>
#include <deque>
#include <optional>
#include <vector>

namespace palpation::acquisition {

class ForceHistory {
 public:
  explicit ForceHistory(double keep_s = 5.0) : keep_s_(keep_s) {}

  // Appends samples (time-ordered, as the sensor delivers them) and forgets samples older
  // than keep_s before the newest.
  void append(const std::vector<hal::ForceSample>& samples);
  // Sample whose time is nearest to t_s (ties go to the earlier one), if it is within
  // max_distance_s; nothing otherwise.
  std::optional<hal::ForceSample> nearest(double t_s, double max_distance_s) const;
  // True once a sample at or after t_s is known: the nearest one can no longer change.
  bool covers(double t_s) const;
  std::size_t size() const { return samples_.size(); }
  void clear() { samples_.clear(); }

 private:
  double keep_s_;
  std::deque<hal::ForceSample> samples_;
};

}  // namespace palpation::acquisition
