#pragma once
// Temporal calibration (issue 14 item 5): the offset between the cameras' clock and the force
// sensor's, estimated from a recording of presses by cross-correlating the tool's tracked
// indentation depth with the measured force (docs/acquisition.md, "Temporal calibration").
//
// Sign convention: offset_s > 0 means the force sensor's clock is AHEAD of the cameras': the
// force sample that measures the scene of camera time t carries the stamp t + offset_s, so
// force times must be shifted by -offset_s to line up with the video.
//
// Pure functions on plain series (no files, no Qt): `palpation time-calibrate` reads the files.

#include <opencv2/core.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace palpation::pipeline {

// A sampled signal: times increasing; NaN values are no measurement (a lost track).
struct TimeSeries {
  std::vector<double> time_s;
  std::vector<double> value;
};

struct TimeOffsetOptions {
  double max_offset_s = 0.5;        // search range: offsets in [-max, +max]
  double grid_step_s = 0.001;       // common resampling grid (the force's 1 kHz)
  int min_presses = 2;              // fewer presses give no result (the spread needs >= 2)
  // A press is an interval where the force exceeds press_fraction of its 99th percentile, at
  // least min_press_s long, whose peak reaches min_press_force_n (noise never does).
  double press_fraction = 0.25;
  double min_press_s = 0.15;
  double min_press_force_n = 1.0;
  // Each press is correlated over its force interval (widened by this on both sides; 0: only
  // where the tool is surely in contact, so the tool's flight before and after, where the
  // force is 0 whatever the depth, does not distort the comparison).
  double window_pad_s = 0.0;
  // The force is compared as |F|^(1 / force_exponent): for an elastic contact F = K x^n this
  // is proportional to the indentation x, the same shape as the depth, so the correlation
  // peak is not pulled by the nonlinearity. 1.5: the Hertz / Hunt-Crossley exponent (thesis 2.6).
  double force_exponent = 1.5;
  double max_gap_s = 0.2;           // depth rows farther apart than this are not interpolated
  double min_peak_ncc = 0.5;        // a correlation peak below this is not a clear peak
};

enum class TimeOffsetStatus { ok, bad_input, not_enough_presses, no_clear_peak };
const char* to_string(TimeOffsetStatus s);  // "ok", "bad input", "not enough presses", "no clear peak"

struct TimeOffsetResult {
  TimeOffsetStatus status = TimeOffsetStatus::bad_input;
  std::string message;                   // one line, names what was wrong (empty when ok)
  double offset_s = std::nan("");        // see the sign convention above
  double uncertainty_s = std::nan("");   // half-width of the 95 % confidence interval
  double peak_ncc = std::nan("");        // of the mean correlation curve
  int presses_found = 0;                 // force intervals that look like presses
  int presses_used = 0;                  // with a clear peak of their own
  std::vector<double> press_offset_s;    // per found press, NaN where it had no clear peak
  bool ok() const { return status == TimeOffsetStatus::ok; }
};

// The offset of `force` (|F|, N) against `depth` (tool indentation depth along the press
// direction, mm, larger = deeper) by normalised cross-correlation per press on a common grid,
// with a parabolic sub-step peak. Never throws; problems are results.
TimeOffsetResult estimate_time_offset(const TimeSeries& depth, const TimeSeries& force,
                                      const TimeOffsetOptions& options = {});

// The force intervals estimate_time_offset treats as presses: [start, end] pairs (force time).
std::vector<cv::Vec2d> find_presses(const TimeSeries& force, const TimeOffsetOptions& options = {});

// Tool positions (mm, camera frame; NaN = lost) projected on the press direction: the
// principal axis of the positions while the force is high, each press centred on its own mean
// (the tool presses along the tissue normal; it moves sideways only between presses), signed
// so that deeper = larger (depth rises with the force). Empty value when there are no presses.
TimeSeries press_depth_mm(const std::vector<double>& time_s, const std::vector<cv::Point3d>& mm,
                          const TimeSeries& force, const TimeOffsetOptions& options = {});

}  // namespace palpation::pipeline
