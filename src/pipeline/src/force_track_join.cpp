#include "pipeline/force_track_join.h"

#include <cmath>

namespace palpation::pipeline {

void ForceTrackJoiner::add_track(const TrackPoint& point) {
  if (!track_.empty() && !(point.time_s > track_.back().time_s)) return;
  track_.push_back(point);
  // Without force (none configured, or the sensor stopped) rows are kept only as long as a
  // late sample could still need them.
  const double oldest_needed = force_.empty() ? point.time_s - kHorizonS : force_.front().time_s;
  while (track_.size() > 2 && track_[1].time_s <= oldest_needed) track_.pop_front();
}

void ForceTrackJoiner::add_force(const hal::ForceSample& sample) { force_.push_back(sample); }

std::size_t ForceTrackJoiner::take(stiffness::PalpationLog& out, bool finish) {
  const double nan = std::nan("");
  std::size_t n = 0;
  while (!force_.empty()) {
    const hal::ForceSample& s = force_.front();
    // Final only once a row after the sample exists: a later row may still bracket it. A
    // sample kHorizonS older than the newest one has waited long enough (the cameras stalled):
    // no pair arrives that late, so it is final without a position.
    const bool expired = force_.back().time_s - s.time_s > kHorizonS;
    if (!finish && !expired && (track_.empty() || !(track_.back().time_s > s.time_s))) break;
    // Drop rows that no later sample can use: the bracketing row j is the last with t <= s.
    while (track_.size() >= 2 && track_[1].time_s <= s.time_s) track_.pop_front();
    cv::Point3d p(nan, nan, nan);
    cv::Point2d q(nan, nan);
    if (track_.size() >= 2 && track_[0].time_s <= s.time_s && track_[1].time_s - track_[0].time_s <= max_gap_s_) {
      const double a = (s.time_s - track_[0].time_s) / (track_[1].time_s - track_[0].time_s);
      p = track_[0].mm + (track_[1].mm - track_[0].mm) * a;
      q = track_[0].px + (track_[1].px - track_[0].px) * a;
    }
    out.time_s.push_back(s.time_s);
    out.force_n.push_back(s.force_valid ? s.f_n : nan);
    out.tool_mm.push_back(p);
    out.image_px.push_back(q);
    force_.pop_front();
    ++n;
  }
  return n;
}

stiffness::PalpationLog join_force_and_track(const std::vector<hal::ForceSample>& force,
                                             const std::vector<TrackPoint>& track, double max_gap_s) {
  ForceTrackJoiner joiner(max_gap_s);
  for (const auto& s : force) joiner.add_force(s);  // first: the rows are then trimmed against them
  for (const auto& t : track) joiner.add_track(t);
  stiffness::PalpationLog log;
  joiner.take(log, true);
  return log;
}

}  // namespace palpation::pipeline
