#pragma once
// Force samples (1 kHz) joined with the tool track (one row per stereo pair, ~30 Hz) into the
// palpation log the stiffness analysis reads: the tool position linearly interpolated at each
// force time between two track rows at most max_gap_s apart, NaN elsewhere (an occluded or
// lost tip is no measurement; prepare_log / OnlinePalpation decide what to do with NaN rows).
// Incremental, so the live pipeline and the offline session loader join the same way: a force
// sample is joined once a track row later than it exists (or at finish()).

#include <hal/types.h>
#include <stiffness/palpation_log.h>

#include <opencv2/core.hpp>

#include <deque>

namespace palpation::pipeline {

struct TrackPoint {
  double time_s = 0.0;
  cv::Point3d mm;  // NaN when the tracker had no position
  cv::Point2d px;  // rectified left image
};

class ForceTrackJoiner {
 public:
  // Pairs reach the pipeline at most this long after the force samples of their time (the
  // capture session waits 0.1 s for force; a queue of 4 pairs is 0.13 s): what is pending
  // beyond it is decided without waiting, so nothing held grows without bound.
  static constexpr double kHorizonS = 2.0;

  explicit ForceTrackJoiner(double max_gap_s = 0.2) : max_gap_s_(max_gap_s) {}

  // Track rows in time order (a row not after the previous one is ignored).
  void add_track(const TrackPoint& point);
  // Force samples in time order.
  void add_force(const hal::ForceSample& sample);
  // Appends to `out` every force sample that can be joined now (all of them with finish),
  // in time order; returns how many.
  std::size_t take(stiffness::PalpationLog& out, bool finish = false);
  std::size_t pending_force() const { return force_.size(); }
  std::size_t held_track_rows() const { return track_.size(); }

 private:
  double max_gap_s_;
  std::deque<TrackPoint> track_;  // only the rows still needed for the pending samples
  std::deque<hal::ForceSample> force_;
};

// The whole-stream join (offline): the same as feeding everything to a ForceTrackJoiner.
stiffness::PalpationLog join_force_and_track(const std::vector<hal::ForceSample>& force,
                                             const std::vector<TrackPoint>& track, double max_gap_s);

}  // namespace palpation::pipeline
