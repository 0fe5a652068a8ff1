#include <acquisition/force_history.h>

#include <algorithm>
#include <cmath>

namespace palpation::acquisition {

void ForceHistory::append(const std::vector<hal::ForceSample>& samples) {
  for (const auto& s : samples) samples_.push_back(s);
  if (samples_.empty()) return;
  const double oldest_kept_s = samples_.back().time_s - keep_s_;
  while (!samples_.empty() && samples_.front().time_s < oldest_kept_s) samples_.pop_front();
}

std::optional<hal::ForceSample> ForceHistory::nearest(double t_s, double max_distance_s) const {
  if (samples_.empty() || !std::isfinite(t_s)) return std::nullopt;
  auto after = std::lower_bound(samples_.begin(), samples_.end(), t_s,
                                [](const hal::ForceSample& s, double t) { return s.time_s < t; });
  auto best = samples_.end();
  if (after != samples_.end()) best = after;
  if (after != samples_.begin()) {
    auto before = std::prev(after);
    // Ties go to the earlier sample: it was measured, the later one may be a future reading.
    if (best == samples_.end() || (t_s - before->time_s) <= (best->time_s - t_s)) best = before;
  }
  if (std::abs(best->time_s - t_s) > max_distance_s) return std::nullopt;
  return *best;
}

bool ForceHistory::covers(double t_s) const { return !samples_.empty() && samples_.back().time_s >= t_s; }

}  // namespace palpation::acquisition
